"""The validation battery: each check runs the model and compares it with an
independent reference from :mod:`.theory` (or the report's figures, docs/reference/scenarios.md#test-drives).

Every check returns a :class:`CheckResult`; tolerances are computed where the
physics gives a number (Magic Formula curvature, step size) and each one is
explained in the check's ``justification``.
"""

from __future__ import annotations

import math

import numpy as np

from . import theory
from .core import CheckResult, Context, Metric, clutch_context, grid_and_legend
from .dlc import DoubleLaneChange
from .limit_checks import check_limit_balance
from .motion_checks import MOTION_CHECKS
from .relax_checks import check_relaxation
from .restart_checks import check_engine_restarts
from .shift_checks import check_shifts
from .wheels_checks import check_wheels

KMH = 1.0 / 3.6


def _car(ctx: Context) -> theory.Car:
    return theory.Car.from_vehicle(ctx.vehicle, ctx.variant)


def _gear_for(car: theory.Car, v: float) -> int:
    """A gear that runs the engine between about 1500 and 4500 rpm at speed v."""
    best = 1
    for g in range(1, len(car.ratios) + 1):
        if car.engine_speed(v, g) >= 1500.0 * theory.RPM:
            best = g
    while best > 1 and car.engine_speed(v, best) > car.w_max * 0.9:
        best -= 1
    return best


def _last(res, column: str, seconds: float, dt: float) -> float:
    n = len(res)
    k = max(1, int(round(seconds / dt)))
    return float(np.mean(res[column][n - k :]))


def _cruise_inputs(v: float) -> dict:
    return {"target_speed_mps": v, "gear_type_switch": 1, "automatic_gear": 6}


# ---- 1. linear single-track theory (ISO 4138) ---------------------------------------------
AY_LINEAR = 1.0  # m/s^2: small enough that the tyres are linear to a fraction of a percent


def _gain_tolerance(car: theory.Car, u: float, deficit: float) -> float:
    """Relative tolerance of a steady gain u/(L + K u^2): the tyres' non-linearity
    ``deficit`` acts on the understeer term only, plus 0.1 % (speed hold, drive force)."""
    k = car.understeer_gradient(u, car.resistance(u))
    return deficit * abs(k) * u * u / (car.L + k * u * u) + 1e-3


def check_steady_state(ctx: Context) -> CheckResult:
    car = _car(ctx)
    speeds = (15.0, 30.0) if ctx.quick else (10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
    rows = []
    for u in speeds:
        k = car.understeer_gradient(u, car.resistance(u))
        delta = (car.L + k * u * u) * AY_LINEAR / (u * u)
        res = ctx.run(
            f"steady_{u:g}",
            30.0,
            {**_cruise_inputs(u), "steer_deg": math.degrees(delta)},
            {"vx_mps": u, "gear": _gear_for(car, u)},
        )
        vx = _last(res, "vx_mps", 1.0, ctx.dt)
        r = math.radians(_last(res, "yaw_rate_dps", 1.0, ctx.dt))
        ay = _last(res, "ay_mps2", 1.0, ctx.dt)
        g_ref, a_ref = car.steady_gains(vx, car.resistance(vx))
        rows.append((u, vx, r / delta, g_ref, ay / delta, a_ref))
    c1, _ = car.cornering_stiffness(20.0)
    alpha_f = car.m * AY_LINEAR * car.b / car.L / c1
    deficit = car.mf_linear_deficit(True, alpha_f)
    # the lateral load transfer (wheel model) adds its own understeer at a_y = AY_LINEAR
    transfer = {
        row[0]: theory.transfer_understeer_excess(car, ctx.vehicle, row[1], AY_LINEAR, True)
        if _has_transfer(ctx)
        else 0.0
        for row in rows
    }
    metrics = []
    for gain, unit, col in (("r/δ", "1/s", 2), ("a_y/δ", "m/s²/rad", 4)):
        for row in rows:
            metrics.append(
                Metric(
                    f"{gain} at {row[0]:g} m/s",
                    row[col + 1],
                    row[col],
                    _gain_tolerance(car, row[1], deficit + transfer[row[0]]),
                    unit,
                    "rel",
                )
            )

    def plot(plt):
        fig, axs = plt.subplots(1, 2, figsize=(10, 4))
        vv = np.linspace(5.0, max(speeds) + 2.0, 60)  # a smooth curve; each point is the Python reference tyre
        gr = np.array([car.steady_gains(v, car.resistance(v)) for v in vv])
        us = [r[1] for r in rows]
        axs[0].plot(us, [r[2] for r in rows], "o-", label="model")
        axs[0].plot(vv, gr[:, 0], "--", label="linear single track u/(L + K u²)")
        axs[0].set_ylabel("yaw-rate gain r/δ [1/s]")
        axs[1].plot(us, [r[4] for r in rows], "o-", label="model")
        axs[1].plot(vv, gr[:, 1], "--", label="linear single track u²/(L + K u²)")
        axs[1].set_ylabel("lateral-acceleration gain a_y/δ [m/s² per rad]")
        grid_and_legend(axs, "speed [m/s]")
        fig.suptitle(f"Steady-state gains at a_y = {AY_LINEAR:g} m/s² (ISO 4138 constant steer angle)")
        return fig

    return CheckResult(
        "steady_state",
        "Linear single track: steady-state gains over speed (ISO 4138)",
        "u/(L + K u²) with K = m/L (b/C_α1 − a/C_α2), C_α = B·C·μ·F_z from the vehicle file at the axle "
        "loads at that speed (aerodynamic lift, eq. 1-13) and the rear capacity left by the drive force "
        "that balances the resistance (friction ellipse, docs/reference/equations.md#tyre-force)",
        [
            f"ε · K u²/(L + K u²) + 0.1 % ({100 * _gain_tolerance(car, min(speeds), deficit):.2f} … "
            f"{100 * _gain_tolerance(car, max(speeds), deficit):.2f} %): the Magic Formula is ε = "
            f"{100 * deficit:.2f} % below its linearisation at the slip angles of a_y = {AY_LINEAR:g} m/s² "
            f"({math.degrees(alpha_f):.2f}° front; B α is the same on both axles), which scales only the "
            "understeer term K u² of the gain; 0.1 % covers the speed hold's residual drift and the drive force "
            "taken as R (the cornering drag F_y1 sin δ adds a little)"
            + (
                f"; plus, on ε, {100 * min(transfer.values()):.2f} … {100 * max(transfer.values()):.2f} % from the "
                f"lateral load transfer at a_y = {AY_LINEAR:g} m/s² (quasi-static single track on the reference "
                "tyres, each axle's tyres at their loads)."
                if any(transfer.values())
                else "."
            )
        ],
        metrics,
        plot,
    )


def _has_transfer(ctx: Context) -> bool:
    """Whether the car's axles see the lateral load transfer (the wheel model's PAC2002 pairs:
    every file in the default variant)."""
    return ctx.variant == "default" and ctx.vehicle.tyre_model is not None


def check_understeer_ramp(ctx: Context) -> CheckResult:
    car = _car(ctx)
    u = 100.0 * KMH
    k_ref = car.understeer_gradient(u, car.resistance(u))
    ay_end = 1.3
    delta_end = (car.L / (u * u) + k_ref) * ay_end
    t0, t1 = 20.0, 50.0
    res = ctx.run(
        "steer_ramp",
        t1,
        {**_cruise_inputs(u), "steer_deg": [[0.0, 0.0], [t0, 0.0], [t1, math.degrees(delta_end)]]},
        {"vx_mps": u, "gear": _gear_for(car, u)},
    )
    t = res["time_s"]
    sel = t > t0 + 1.0
    delta = np.radians(res["steer_deg"][sel])
    r = np.radians(res["yaw_rate_dps"][sel])
    vx = res["vx_mps"][sel]
    ay = res["ay_mps2"][sel]
    y = delta - car.L * r / vx
    fit = (ay >= 0.2) & (ay <= 1.0)
    k_meas = float(np.polyfit(ay[fit], y[fit], 1)[0]) if fit.sum() > 10 else float("nan")
    c1, _ = car.cornering_stiffness(u)
    alpha_top = car.m * 1.0 * car.b / car.L / c1
    deficit = car.mf_linear_deficit(True, alpha_top)
    # the lateral load transfer (wheel model): its own slope excess at the top of the fit
    transfer = theory.transfer_understeer_excess(car, ctx.vehicle, u, 1.0) if _has_transfer(ctx) else 0.0
    tol = 3.0 * deficit + transfer + 1e-3
    to_deg_g = math.degrees(1.0) * car.g
    metrics = [Metric("understeer gradient K at 100 km/h", k_ref * to_deg_g, k_meas * to_deg_g, tol, "deg/g", "rel")]

    def plot(plt):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        sw = np.degrees(delta) * car.steering_ratio
        ax.plot(ay, sw, "-", label="model (slow steer ramp at 100 km/h)")
        aa = np.linspace(0.0, ay.max(), 50)
        ax.plot(
            aa,
            np.degrees((car.L / (u * u) + k_ref) * aa) * car.steering_ratio,
            "--",
            label=f"linear theory δ = L/R + K a_y, K = {k_ref * to_deg_g:.3f} deg/g",
        )
        ax.axvspan(0.2, 1.0, color="0.9", label="fit range")
        ax.set_xlabel("lateral acceleration a_y [m/s²]")
        ax.set_ylabel("steering-wheel angle [deg]")
        ax.grid(True)
        ax.legend()
        ax.set_title("Understeer gradient from a slow steer ramp (ISO 4138)")
        return fig

    return CheckResult(
        "understeer",
        "Understeer gradient from a slow steer ramp",
        "K = m/L (b/C_α1 − a/C_α2) from the axle cornering stiffnesses at the loads at 100 km/h",
        [
            f"±{100 * tol:.2f} %: the fitted slope of δ − L r/u over a_y = 0.2 … 1.0 m/s² includes the Magic "
            f"Formula's curvature, whose local slope excess is 3 × {100 * deficit:.2f} % at 1 m/s² (the "
            "deficit grows with α²), plus 0.1 % for the fit"
            + (
                f", plus {100 * transfer:.2f} %: the lateral load transfer's own slope excess at 1 m/s² "
                "(quasi-static single track on the reference tyres, each axle's pair at its loads; the linear "
                "K at a_y → 0 is the documented one)."
                if transfer
                else "."
            )
        ],
        metrics,
        plot,
    )


# ---- 2. ISO 7401 step steer ------------------------------------------------------------------
def step_metrics(t: np.ndarray, r: np.ndarray, r_ss: float, t50: float) -> tuple[float, float, float]:
    """ISO 7401: response time (50 % steer to 90 % of the steady yaw rate), peak
    response time (50 % steer to the yaw-rate peak), overshoot (peak / steady - 1)."""
    after = t >= t50
    tt, rr = t[after], r[after]
    idx = np.nonzero(rr >= 0.9 * r_ss)[0]
    if idx.size == 0 or idx[0] == 0:
        t90 = float("nan")
    else:
        k = int(idx[0])
        t90 = float(tt[k - 1] + (0.9 * r_ss - rr[k - 1]) * (tt[k] - tt[k - 1]) / (rr[k] - rr[k - 1]))
    kp = int(np.argmax(rr))
    if 0 < kp < rr.size - 1:  # parabola through the three samples around the peak
        y0, y1, y2 = rr[kp - 1], rr[kp], rr[kp + 1]
        den = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        t_peak = float(tt[kp] + shift * (tt[kp + 1] - tt[kp]))
        peak = float(y1 - 0.25 * (y0 - y2) * shift)
    else:
        t_peak, peak = float(tt[kp]), float(rr[kp])
    return t90 - t50, t_peak - t50, peak / r_ss - 1.0


def check_step_steer(ctx: Context) -> CheckResult:
    car = _car(ctx)
    u = 80.0 * KMH
    fx = car.resistance(u)
    _, a_gain = car.steady_gains(u, fx)
    delta = AY_LINEAR / a_gain
    t0, ramp, t_end = 30.0, 0.02, 36.0  # 30 s of cruising first: the speed hold settles
    res = ctx.run(
        "step_steer",
        t_end,
        {**_cruise_inputs(u), "steer_deg": [[0.0, 0.0], [t0, 0.0], [t0 + ramp, math.degrees(delta)]]},
        {"vx_mps": u, "gear": _gear_for(car, u)},
    )
    t = res["time_s"]
    r = np.radians(res["yaw_rate_dps"])
    r_ss = _last(res, "yaw_rate_dps", 1.0, ctx.dt) * math.pi / 180.0
    vx = float(np.mean(res["vx_mps"][t >= t0]))
    t50 = t0 + 0.5 * ramp
    m_tr, m_tp, m_os = step_metrics(t, r, r_ss, t50)
    tt = np.arange(t0 - 0.5, t_end, 1e-4)  # the linear car at rest until the steer starts at t0
    dd = np.interp(tt, [t0, t0 + ramp], [0.0, delta])
    rr = car.yaw_response(vx, tt, dd, car.resistance(vx))
    g_ref, _ = car.steady_gains(vx, car.resistance(vx))
    r_tr, r_tp, r_os = step_metrics(tt, rr, g_ref * delta, t50)
    so = car.second_order(vx, car.resistance(vx))
    c1, _ = car.cornering_stiffness(u)
    deficit = car.mf_linear_deficit(True, car.m * AY_LINEAR * car.b / car.L / c1)
    if _has_transfer(ctx):  # the lateral load transfer's own understeer at the step's a_y
        ay_ss = r_ss * vx
        deficit += theory.transfer_understeer_excess(car, ctx.vehicle, vx, abs(ay_ss), True)
    g_tol = _gain_tolerance(car, vx, deficit)
    t_tol = 1.5 * ctx.dt + 5e-4
    metrics = [
        Metric("steady yaw-rate gain r/δ", g_ref, r_ss / delta, g_tol, "1/s", "rel"),
        Metric("response time T_r (50 % steer → 90 % r_ss)", r_tr, m_tr, t_tol, "s"),
        Metric("peak response time T_p", r_tp, m_tp, 2.0 * t_tol, "s"),
        Metric("yaw-rate overshoot", 100 * r_os, 100 * m_os, 0.25, "%"),
    ]

    def plot(plt):
        fig, ax = plt.subplots(figsize=(8, 4.5))
        sel = (t >= t0 - 0.2) & (t <= t0 + 1.5)
        ax.plot(t[sel] - t50, np.degrees(r[sel]), "-", label="model")
        sr = (tt >= t0 - 0.2) & (tt <= t0 + 1.5)
        ax.plot(
            tt[sr] - t50,
            np.degrees(rr[sr]),
            "--",
            label=(f"linear single track: ω_n = {so['wn']:.2f} rad/s, ζ = {so['zeta']:.3f}, T_z = {so['tz']:.3f} s"),
        )
        ax.axhline(0.9 * math.degrees(g_ref * delta), color="0.6", lw=0.8, label="90 % of steady state")
        ax.set_xlabel("time from 50 % steer [s]")
        ax.set_ylabel("yaw rate [deg/s]")
        ax.grid(True)
        ax.legend(loc="lower right")
        ax.set_title(f"ISO 7401 step steer at 80 km/h, δ = {math.degrees(delta):.3f}° road wheel")
        return fig

    lagged = car.relaxation_times(vx)[0] > 0.0
    reference = (
        "analytic response of the linear single track (second-order transfer function r/δ = "
        "G (1 + T_z s)/(1 + 2ζ s/ω_n + s²/ω_n²), solved exactly with scipy.signal.lsim for the same "
        f"{1000 * ramp:.0f} ms steer ramp)"
    )
    if lagged:
        t1, t2 = car.relaxation_times(vx)
        reference += (
            f"; each axle's side force lagging on its relaxation length, τ_i = σ_α,i / u = {1000 * t1:.1f}, "
            f"{1000 * t2:.1f} ms (PTY1, PTY2 of the tyre file; the ω_n, ζ shown are without it)"
        )
    return CheckResult(
        "step_steer",
        "ISO 7401 step steer: yaw-rate response",
        reference,
        [
            f"gain ±{100 * g_tol:.2f} %: Magic Formula curvature at a_y = {AY_LINEAR:g} m/s², on the understeer "
            "term only, as in the steady-state check; "
            f"times ±{1000 * t_tol:.0f} ms (peak ±{2000 * t_tol:.0f} ms): the fixed step shifts a response by at "
            "most 1.5 steps (the steer is sampled, the state is advanced once per step) and the peak is flat; "
            "overshoot ±0.25 points: the transient's peak is where the tyres are least linear and the speed "
            "dips by 0.05 %."
        ],
        metrics,
        plot,
    )


# ---- 3. coast-down -----------------------------------------------------------------------------
def check_coast_down(ctx: Context) -> CheckResult:
    car = _car(ctx)
    v0 = 130.0 * KMH
    duration = 60.0 if ctx.quick else 200.0
    res = ctx.run("coast_down", duration, {}, {"vx_mps": v0})
    t = res["time_s"]
    v = res["vx_mps"]
    v_ref = theory.coast_down(car, v0, duration, t)
    marks = (100.0, 80.0) if ctx.quick else (100.0, 60.0, 20.0)
    metrics = []
    for kmh in marks:
        tr = theory.time_to(t, -v_ref, -kmh * KMH)
        tm = theory.time_to(t, -v, -kmh * KMH)
        metrics.append(Metric(f"time 130 → {kmh:g} km/h", tr, tm, 1e-4, "", "rel"))
    moving = v_ref > 2.0
    dv = float(np.max(np.abs(v[moving] - v_ref[moving])))
    metrics.append(Metric("largest speed difference (V > 2 m/s)", 0.0, dv, 1e-3, "m/s", "max"))
    for m in metrics[:-1]:
        m.unit = "s"

    def plot(plt):
        fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        axs[0].plot(t, v * 3.6, "-", label="model (neutral)")
        axs[0].plot(t, v_ref * 3.6, "--", label="eq. 1-17 with m_app, scipy DOP853")
        axs[0].set_ylabel("speed [km/h]")
        axs[0].legend()
        axs[1].plot(t, (v - v_ref) * 1000.0, "-", label="model − reference")
        axs[1].set_ylabel("speed difference [mm/s]")
        axs[1].set_xlabel("time [s]")
        axs[1].legend()
        for ax in axs:
            ax.grid(True)
        fig.suptitle("Coast-down from 130 km/h in neutral")
        return fig

    return CheckResult(
        "coast_down",
        "Coast-down in neutral",
        "m_app dV/dt = −R(V), R of eq. 1-17 (rolling f0 + K V² on the lift-reduced load, aerodynamic drag), "
        "m_app = m + J_w/r² (docs/reference/equations.md#final-drive), integrated with scipy DOP853 (rtol 1e-11)",
        [
            "times ±0.01 %, speed within 1 mm/s: the fixed 1 ms step's O(dt) error is about dt/2 · |dV/dt| ≤ "
            "0.25 mm/s at the start and shrinks; a wrong coefficient or a missing inertia term (3.5 %) moves the "
            "times by percent."
        ],
        metrics,
        plot,
    )


# ---- 4. acceleration and top speed ---------------------------------------------------------
#: How the acceleration check reads a car with wheel spin states.
WHEELS_ACCEL_NOTE = (
    "wheel spin states (docs/tyres.md): the engine turns with the driven wheels, which slip ahead of the "
    "road by the PAC2002 tyre's kappa at the force they pass (solved on the independent evaluation), and "
    "with them their inertia weighs (1 + kappa) times; the automatic shifts on road speed; the launch "
    "clutch's traction limit is the tyre's peak F_x; a wheelspin launch is bounded by that peak (the "
    "wheels check compares it with and without traction control); the in-gear runs are timed from "
    "85 km/h, after the free-rolling wheels have spun up to their drive slip (about 0.2 s)"
)


def check_acceleration(ctx: Context) -> CheckResult:
    ctx, locked_note = clutch_context(ctx)
    car = _car(ctx)
    wheels = car.pac is not None
    metrics = []
    # 0-100 km/h, automatic, full throttle from rest
    res = ctx.run("full_throttle", 15.0, {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": 1.0})
    t_ref, v_ref, events = theory.automatic_launch(car, 100.0 * KMH, 15.0)
    t_m = theory.time_to(res["time_s"], res["vx_mps"], 100.0 * KMH)
    t_r = theory.time_to(t_ref, v_ref, 100.0 * KMH)
    n_events = max(1, len(events))
    tol_0100 = n_events * ctx.dt + 5e-4 * t_r
    driven = res["slip_ratio_rear" if car.driven_rear else "slip_ratio_front"]
    if wheels and float(np.max(driven)) > car.peak_drive_slip():
        # the tyres pass their peak (and traction control acts): no power balance holds, but
        # nothing beats the peak traction the reference assumes
        metrics.append(
            Metric(
                "0–100 km/h, automatic, tyres past their peak: no faster than at the peak",
                t_r,
                t_m,
                tol_0100,
                "s",
                "min",
            )
        )
    else:
        metrics.append(Metric("0–100 km/h, automatic, full throttle", t_r, t_m, tol_0100, "s"))
    # launch at the traction limit: manual, engine revved, clutch dropped
    launch = ctx.run(
        "launch",
        4.0,
        {"manual_gear_stick": 1, "throttle_pedal": 1.0, "clutch_pedal": [[0.0, 1.0], [1.5, 1.0], [1.55, 0.0]]},
        {"gear": 1},
    )
    vx = launch["vx_mps"]
    wheel = launch["wheel_speed_rpm"] * theory.RPM * car.r
    spin = (wheel > vx * 1.02 + 0.1) & (vx > 0.5) & (launch["time_s"] > 1.6)
    if spin.any() and wheels:
        # past its peak a spinning PAC2002 tyre gives less than the peak: the peak is a bound
        v_grid = np.linspace(float(vx[spin].min()), float(vx[spin].max()), 17)
        a_ref = np.interp(vx[spin], v_grid, [car.traction_limited_accel(v) for v in v_grid])
        metrics.append(
            Metric(
                "wheelspin launch: mean acceleration at most the tyre's peak traction allows",
                float(np.mean(a_ref)),
                float(np.mean(launch["ax_mps2"][spin])),
                0.0,
                "m/s²",
                "max",
            )
        )
    elif wheels:
        metrics.append(Metric("launch: driven tyres reach their limit", 1.0, 0.0, 0.0, "", "abs"))
    # 80-120 km/h in 4th and 5th
    in_gear = {}
    # free-rolling wheels at the start take about 0.2 s to reach their drive slip: time them from 85 km/h
    v_from = 85.0 if wheels else 80.0
    for g in (4, 5):
        r = ctx.run(
            f"in_gear_{g}", 20.0, {"manual_gear_stick": g, "throttle_pedal": 1.0}, {"vx_mps": 80.0 * KMH, "gear": g}
        )
        t_from = theory.time_to(r["time_s"], r["vx_mps"], v_from * KMH)
        tm = theory.time_to(r["time_s"], r["vx_mps"], 120.0 * KMH) - t_from
        tr, tt, vv = theory.gear_acceleration(car, g, 80.0 * KMH, 120.0 * KMH)
        tr -= theory.time_to(tt, vv, v_from * KMH)
        in_gear[g] = (r, tt, vv)
        metrics.append(Metric(f"{v_from:.0f}–120 km/h in {g}th gear", tr, tm, 2e-4, "s", "rel"))
    # top speed in each gear
    gears = (2, 5) if ctx.quick else tuple(range(1, len(car.ratios) + 1))
    tops = []
    for g in gears:
        v_top = theory.top_speed(car, g)
        r = ctx.run(
            f"top_speed_{g}",
            200.0,
            {"manual_gear_stick": g, "throttle_pedal": 1.0},
            {"vx_mps": 0.97 * v_top, "gear": g},
        )
        v_end = _last(r, "vx_mps", 1.0, ctx.dt)
        tops.append((g, v_top, v_end, r))
        metrics.append(Metric(f"top speed in gear {g}", v_top * 3.6, v_end * 3.6, 1e-4, "km/h", "rel"))
    best = max(tops, key=lambda x: x[1])
    notes = [
        "0–100 km/h reference phases: " + ", ".join(f"{m} {g} at {t:.2f} s" for t, m, g in events),
        f"top speed {best[1] * 3.6:.1f} km/h in gear {best[0]} (power balance)",
        *([WHEELS_ACCEL_NOTE] if wheels else []),
    ]

    def plot(plt):
        fig, axs = plt.subplots(1, 3, figsize=(15, 4.5))
        axs[0].plot(res["time_s"], res["vx_mps"] * 3.6, "-", label="model, automatic")
        axs[0].plot(t_ref, v_ref * 3.6, "--", label="power balance + traction limit, scipy")
        axs[0].axhline(100.0, color="0.6", lw=0.8)
        axs[0].set(xlabel="time [s]", ylabel="speed [km/h]", title="full throttle from rest")
        for g, (r, tt, vv) in in_gear.items():
            (line,) = axs[1].plot(r["time_s"], r["vx_mps"] * 3.6, "-", label=f"model, gear {g}")
            axs[1].plot(tt, vv * 3.6, "--", color=line.get_color(), label=f"reference, gear {g}")
        axs[1].set_xlim(0, 14)
        axs[1].set_ylim(75, 125)
        axs[1].set(xlabel="time [s]", ylabel="speed [km/h]", title="80–120 km/h in gear")
        vv = np.linspace(1.0, 70.0, 400)
        axs[2].plot(vv * 3.6, [car.resistance(v) for v in vv], "k--", label="resistance R(V), eq. 1-17")
        for g in range(1, len(car.ratios) + 1):
            vg = vv[[car.engine_speed(v, g) <= car.w_max for v in vv]]
            axs[2].plot(vg * 3.6, [car.drive_force(v, g) for v in vg], "--", lw=0.8)
        for g, _v_top, v_end, _ in tops:
            axs[2].plot([v_end * 3.6], [car.resistance(v_end)], "o", label=f"model top speed, gear {g}")
        axs[2].set_xlabel("speed [km/h]")
        axs[2].set_ylabel("force [N]")
        axs[2].set_ylim(0, 9000)
        axs[2].set_title("traction η T_max i/r per gear (dashed) vs resistance")
        grid_and_legend(axs, fontsize=7)
        return fig

    return CheckResult(
        "acceleration",
        "Acceleration and top speed",
        "power balance from the parameter file: m_app dV/dt = η T_max(ω) i_g i_fd / r − R(V) with m_app of "
        "docs/reference/equations.md#final-drive, the automatic's shift speed and interruption and its launch clutch, "
        "the driven axle limited (default) "
        "to the PAC2002 tyre's peak F_x with load transfer (a wheelspin launch bounded by it; the engine speed "
        "carries the tyre's slip at the force it passes), integrated with "
        "scipy; top speed where η T_max i/r = R (brentq)",
        [
            f"0–100 km/h ±{tol_0100:.3f} s: each of the {n_events} mode changes (lock, shift, resume) happens at a "
            "step boundary, up to one step late, plus 0.05 % for the O(dt) integration error;",
            "wheelspin launch: at most what the tyre's peak traction allows (past the peak a PAC2002 tyre gives less);",
            "80–120 km/h ±0.02 %: one locked gear, smooth torque curve, only the O(dt) integration error "
            "(dt/2 over a 9 s run ≈ 0.006 %);",
            "top speed ±0.01 %: an equilibrium, no integration error; 200 s are > 10 time constants of the approach.",
        ],
        metrics,
        plot,
        [*notes, *locked_note],
    )


# ---- 5. braking and the handbrake --------------------------------------------------------------
#: How the braking check reads a car with wheel spin states.
WHEELS_BRAKE_NOTE = (
    "wheel spin states (docs/tyres.md): brakes are torques on the wheels and the tyre's force follows its "
    "slip with the relaxation length sigma_kappa, so the stop may run up to sigma_kappa beyond the "
    "power-balance distance; on the handbrake run the rear wheels stop turning under the handbrake and "
    "then slide at kappa = -1, where the force is compared with the independent PAC2002 evaluation (within "
    "0.3 %: the side force follows the turning slip angle after its relaxation time, a few ms while it "
    "slides) and the friction use with its mu_peak"
)


def _rear_transfer(ctx: Context) -> float:
    """(1 - phi) h / t_2 [m] of a car whose axles see the lateral load transfer, else 0."""
    if not _has_transfer(ctx):
        return 0.0
    v = ctx.vehicle.values
    phi = theory._optional(ctx.vehicle, theory.ROLL_SHARE)
    return (1.0 - phi) * v["body.cg_height_m"] / v["body.track_rear_m"]


def _locked_rear_forces(car: theory.Car, hb, transfer: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Independent rear-axle force and mu_peak of a PAC2002 car on the handbrake run's rows:
    the locked wheel slides at kappa = -1, the slip angle from the body's motion. ``transfer``
    [m]: the rear's lateral load transfer per newton of the tyres' side force, (1 - phi) h / t_2,
    applied to the previous row's side force (docs/model.md "Limit balance"): each tyre then
    counts as half the mirrored pair at twice its load."""
    from . import pac2002_reference as ref

    assert car.pac is not None
    u = hb["vx_mps"]
    tan_a = -(hb["vy_mps"] - car.b * np.radians(hb["yaw_rate_dps"])) / np.maximum(np.abs(u), 0.1)
    kappa = -np.ones_like(u)
    alpha = np.arctan(tan_a)
    fz = hb["fz_rear_n"]
    fx, fy, _, _, _, mu_peak = ref.axle(car.pac[1], kappa, alpha, fz, car.mu)
    if transfer:
        steer = np.radians(hb["steer_deg"])
        side = hb["fx_front_n"] * np.sin(steer) + hb["fy_front_n"] * np.cos(steer) + hb["fy_rear_n"]
        d = np.minimum(np.abs(transfer * np.concatenate(([0.0], side[:-1]))), 0.5 * fz)
        inner = ref.axle(car.pac[1], kappa, alpha, fz - 2.0 * d, car.mu)
        outer = ref.axle(car.pac[1], kappa, alpha, fz + 2.0 * d, car.mu)
        fx = 0.5 * (inner[0] + outer[0])
        fy = 0.5 * (inner[1] + outer[1])
    return np.hypot(fx, fy), mu_peak


def check_braking(ctx: Context) -> CheckResult:
    car = _car(ctx)
    wheels = car.pac is not None
    v0 = 100.0 * KMH
    t_b = 0.0
    res = ctx.run("brake_100", 6.0, {"brake_pedal": 1.0}, {"vx_mps": v0})
    t = res["time_s"]
    k_b = int(np.nonzero(t >= t_b - 1e-12)[0][0])
    stopped = np.nonzero((res["vx_mps"] == 0.0) & (t > t_b))[0]
    if stopped.size:
        k_s = int(stopped[0])
        s_meas = float(res["distance_m"][k_s] - res["distance_m"][k_b])
        t_stop = float(t[k_s] - t[k_b])
    else:
        s_meas = t_stop = float("nan")
    s_ref, s_simple = theory.stopping_distance(car, v0)
    beyond = car.brakes_beyond_peak() if wheels else (False, False)
    if any(beyond):
        # brakes beyond the tyres' peak: the stop lies between the tyres' peak and their
        # sliding friction, each with load transfer and drag (theory.pac_stopping_distance);
        # with ABS on and both axles beyond their peak, within 5 % of the peak's stop
        s_peak = theory.pac_stopping_distance(car, v0, locked=False)
        s_slide = theory.pac_stopping_distance(car, v0, locked=True)
        sigma = max(car.relaxation_length(True), car.relaxation_length(False))
        if all(beyond) and ctx.vehicle.values.get("driver_aids.abs", False):
            name = "stopping distance from 100 km/h, ABS: within [0.99, 1.05] x the tyres' peak stop"
            band = (0.99 * s_peak, 1.05 * s_peak)
        else:
            name = "stopping distance from 100 km/h, brakes beyond the tyres' peak: within [peak, sliding] bounds"
            band = (0.99 * s_peak, s_slide + sigma)
        stop = Metric(name, band, s_meas, 0.0, "m", "band")
    elif wheels:
        # the tyres' force builds over their relaxation length: the car runs at most sigma further
        sigma = max(car.relaxation_length(True), car.relaxation_length(False))
        stop = Metric(
            "stopping distance from 100 km/h, full pedal (within the relaxation length sigma_kappa beyond)",
            (s_ref * (1.0 - 5e-4), s_ref + sigma),
            s_meas,
            0.0,
            "m",
            "band",
        )
    else:
        stop = Metric("stopping distance from 100 km/h, full pedal", s_ref, s_meas, 5e-4, "m", "rel")
    metrics = [
        stop,
        Metric(
            "stays stopped (min speed after the stop)",
            0.0,
            float(np.min(res["vx_mps"][k_b:])) if stopped.size else -1.0,
            0.0,
            "m/s",
            "min",
        ),
    ]
    # handbrake turn: the locked rear axle slides on its friction circle
    v1 = 60.0 * KMH
    hb = ctx.run(
        "handbrake_turn", 4.0, {"steer_deg": 3.0, "handbrake": [[0.0, 0.0], [1.0, 0.0], [1.2, 1.0]]}, {"vx_mps": v1}
    )
    th = hb["time_s"]
    force = np.hypot(hb["fx_rear_n"], hb["fy_rear_n"])
    if wheels:
        # the handbrake stops the rear wheels within a second; 0.3 s later (over 5 relaxation
        # times sigma / V) their slip is -1, and while the car still runs forwards the axle's
        # force is the independent PAC2002 axle's at kappa = -1
        f_ref, mu_rows = _locked_rear_forces(car, hb, _rear_transfer(ctx))
        stood = hb["wheel_speed_rear_rpm"] == 0.0
        k_lock = int(np.argmax(stood)) if stood.any() else len(th)
        locked = stood & (th >= th[min(k_lock, len(th) - 1)] + 0.3) & (hb["vx_mps"] > 2.0)
        limit = mu_rows * hb["fz_rear_n"]
        ratio = force / limit
        dev = float(np.max(np.abs(force[locked] / f_ref[locked] - 1.0))) if locked.any() else 1.0
        metrics.append(
            Metric("locked rear: force against the PAC2002 axle at kappa = -1", 0.0, dev * 100.0, 0.3, "%", "max")
        )
    else:
        locked = (th >= 1.2) & (np.hypot(hb["vx_mps"], hb["vy_mps"]) > 2.0)
        limit = car.mu * hb["fz_rear_n"]
        ratio = force / limit
        metrics.append(
            Metric(
                "rear force / (μ F_z2) while the handbrake locks the rear",
                1.0,
                float(np.max(np.abs(ratio[locked] - 1.0))) + 1.0 if locked.any() else 0.0,
                1e-6,
                "",
                "abs",
            )
        )
    before = (th > 0.5) & (th < 1.0)
    metrics.append(
        Metric("rear friction use before the pull (below the limit)", 1.0, float(np.max(ratio[before])), 0.0, "", "max")
    )

    def plot(plt):
        fig, axs = plt.subplots(1, 2, figsize=(12, 4.5))
        sel = (t >= t_b - 0.2) & (t <= t_b + t_stop + 0.5 if stopped.size else t < 8)
        axs[0].plot(res["distance_m"][sel] - res["distance_m"][k_b], res["vx_mps"][sel] * 3.6, "-", label="model")
        vv = np.linspace(0.0, v0, 200)
        a0 = v0 * v0 / (2 * s_simple)
        axs[0].plot(
            (v0**2 - vv**2) / (2 * a0),
            vv * 3.6,
            "--",
            label=f"v²/(2a), a = μ_b g m/m_app = {a0:.2f} m/s² → {s_simple:.2f} m",
        )
        axs[0].axvline(s_ref, color="0.5", ls=":", label=f"with resistance and lift (scipy): {s_ref:.2f} m")
        axs[0].set(
            xlabel="distance from brake application [m]", ylabel="speed [km/h]", title="full braking from 100 km/h"
        )
        phi = np.linspace(0, 2 * np.pi, 200)
        lim = limit
        axs[1].plot(np.cos(phi), np.sin(phi), "--", label="friction circle |F| = μ F_z2")
        show = th < 1.2
        axs[1].plot(
            hb["fx_rear_n"][show] / lim[show],
            hb["fy_rear_n"][show] / lim[show],
            "-",
            label="model rear axle, rolling (t < 1.2 s)",
        )
        axs[1].plot(
            hb["fx_rear_n"][locked] / lim[locked],
            hb["fy_rear_n"][locked] / lim[locked],
            "-",
            lw=3,
            label="model rear axle, handbrake locked",
        )
        axs[1].set_aspect("equal")
        axs[1].set(
            xlabel="F_x rear / (μ F_z2)",
            ylabel="F_y rear / (μ F_z2)",
            title="handbrake turn at 60 km/h, 3° steer: rear axle saturates",
        )
        grid_and_legend(axs, fontsize=8)
        return fig

    return CheckResult(
        "braking",
        "Braking: stopping distance and the handbrake turn",
        "s = ∫ m_app V dV / (F_b + R) with F_b = μ_b1 F_z1 + μ_b2 F_z2 (eq. 1-23) at the loads of eq. 1-24, 1-25, "
        "each axle saturated at μ F_z (a locked axle slides at μ F_z, without wheel inertia or rolling resistance), "
        "scipy quad; v²/(2a) shown for scale. Handbrake: F_hb = μ_hb F_z2 > μ F_z2 "
        "locks the rear, whose force is then μ F_z2 against the sliding (docs/reference/equations.md#brakes)",
        [
            "stopping distance ±0.05 %: the only difference is the fixed step's O(dt) error, v0·dt/2 ≈ 14 mm = 0.03 %;",
            "friction circle ±1e-6: a sliding axle's force is exactly μ F_z by the law of "
            "docs/reference/equations.md#brakes, so any slack "
            "is a defect.",
        ],
        metrics,
        plot,
        [
            f"simple v²/(2a) with a = μ_b g m/m_app: {s_simple:.2f} m; stop after {t_stop:.3f} s",
            *([WHEELS_BRAKE_NOTE] if wheels else []),
        ],
    )


# ---- 6. low speed -------------------------------------------------------------------------------
def _circle_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares circle (algebraic fit): centre and radius."""
    A = np.column_stack([x, y, np.ones_like(x)])
    b = x * x + y * y
    c, *_ = np.linalg.lstsq(A, b, rcond=None)
    xc, yc = c[0] / 2, c[1] / 2
    return xc, yc, math.sqrt(c[2] + xc * xc + yc * yc)


def check_low_speed(ctx: Context) -> CheckResult:
    car = _car(ctx)
    metrics = []
    notes: list[str] = []
    # standstill at full lock
    still = ctx.run("standstill_full_lock", 10.0, {"steering_wheel": 1.0})
    disp = float(np.max(np.hypot(still["x_m"], still["y_m"])))
    metrics.append(Metric("standstill at full lock: largest displacement in 10 s", 0.0, disp, 1e-9, "m", "max"))
    metrics.append(
        Metric(
            "standstill at full lock: largest |yaw rate|",
            0.0,
            float(np.max(np.abs(still["yaw_rate_dps"]))),
            1e-9,
            "deg/s",
            "max",
        )
    )
    # walking-pace kinematic circles, forwards and in reverse
    r_kin = math.hypot(car.b, car.L / math.tan(car.delta_max))
    # the dynamic share of the blend differs from the kinematic model by K u^2 / L, and a drive
    # force on the steered axle adds F_x1 / C_a1 (tractive-force steer)
    c1, _ = car.cornering_stiffness(1.0)
    circle_tol = (
        abs(car.understeer_gradient(1.0)) / car.L + (0.0 if car.driven_rear else car.resistance(1.0) / c1) + 5e-4
    )
    if car.pac is not None:
        # with wheel spin states the front wheels' own rolling resistance is a force on the steered axle
        circle_tol += car.rolling_force(1.0)[0] / c1
    duration = 30.0 if ctx.quick else 45.0
    circles = {}
    for label, sel in (("forward", 1), ("reverse", -1)):
        res = ctx.run(
            f"circle_{label}",
            duration,
            {"target_speed_mps": 1.0, "gear_type_switch": 1, "automatic_gear": sel, "steering_wheel": 1.0},
        )
        keep = res["time_s"] > duration - 15.0
        xc, yc, radius = _circle_fit(res["x_m"][keep], res["y_m"][keep])
        u = _last(res, "vx_mps", 5.0, ctx.dt)
        r = math.radians(_last(res, "yaw_rate_dps", 5.0, ctx.dt))
        circles[label] = (res, keep, xc, yc, radius)
        metrics.append(Metric(f"walking-pace circle radius, {label}", r_kin, radius, circle_tol, "m", "rel"))
        metrics.append(
            Metric(
                f"yaw rate at walking pace, {label} (u tan δ / L)",
                math.degrees(u * math.tan(car.delta_max) / car.L),
                math.degrees(r),
                circle_tol,
                "deg/s",
                "rel",
            )
        )
    # hill hold and roll-back on 20 %
    grade = math.atan(0.2)
    zf = 0.2 * car.L
    slope = {"z_fr": zf, "z_fl": zf}
    hold = ctx.run("hill_hold", 10.0, {**slope, "handbrake": 1.0})
    metrics.append(
        Metric(
            "hill hold on 20 % with the handbrake: largest displacement",
            0.0,
            float(np.max(np.hypot(hold["x_m"], hold["y_m"]))),
            1e-9,
            "m",
            "max",
        )
    )
    roll = ctx.run("roll_back", 3.0, dict(slope))
    v = roll["vx_mps"]
    # with wheel spin states the wheels first spin up through the tyres' relaxation (a ring of the
    # wheel on the tyre's spring, damped by the low-speed damping): 0.3 s
    moving = (v < -0.05) & (roll["time_s"] > (0.3 if car.pac is not None else 0.05))
    m_app = car.m_app(None)

    def a_ref(vv):
        s = abs(vv)
        resist = (car.f0 + car.k_roll * s * s) * (
            car.m * car.g * math.cos(grade) - car.lift(s)
        ) + 0.5 * car.rho * car.area * car.cx * s * s
        return (-car.m * car.g * math.sin(grade) + resist) / m_app

    a_r = np.array([a_ref(x) for x in v[moving]])
    a_m = roll["ax_mps2"][moving]
    a_static = -car.g * (math.sin(grade) - car.f0 * math.cos(grade)) * car.m / m_app
    a_at = float(np.interp(0.5, -v[moving], a_m)) if moving.any() else float("nan")
    metrics.append(Metric("roll-back acceleration on 20 % at 0.5 m/s, neutral", a_static, a_at, 1e-4, "m/s²", "rel"))
    metrics.append(
        Metric(
            "roll-back: largest deviation from g(sin α − f cos α)·m/m_app",
            0.0,
            float(np.max(np.abs(a_m / a_r - 1.0))) * 100 if moving.any() else float("nan"),
            0.01,
            "%",
            "max",
        )
    )

    def plot(plt):
        fig, axs = plt.subplots(1, 2, figsize=(12, 5))
        phi = np.linspace(0, 2 * np.pi, 200)
        for label, (res, _keep, xc, yc, _radius) in circles.items():
            (line,) = axs[0].plot(res["x_m"], res["y_m"], "-", label=f"model, {label} at 1 m/s, full lock")
            axs[0].plot(
                xc + r_kin * np.cos(phi),
                yc + r_kin * np.sin(phi),
                "--",
                color=line.get_color(),
                label=f"kinematic circle √(b² + (L/tan δ)²) = {r_kin:.3f} m",
            )
        axs[0].plot(still["x_m"], still["y_m"], "k+", ms=12, label="standstill at full lock (10 s)")
        axs[0].set_aspect("equal")
        axs[0].set(xlabel="x [m]", ylabel="y [m]", title="low speed at full lock")
        tr = roll["time_s"]
        axs[1].plot(tr, roll["vx_mps"], "-", label="model roll-back speed (neutral, no brake)")
        axs[1].plot(tr, np.minimum(a_static * (tr - tr[0]), 0.0), "--", label="a t, a = −g(sin α − f0 cos α) m/m_app")
        axs[1].plot(
            hold["time_s"][hold["time_s"] <= 3.0],
            hold["vx_mps"][hold["time_s"] <= 3.0],
            "-",
            label="model with the handbrake: held",
        )
        axs[1].set(xlabel="time [s]", ylabel="speed [m/s]", title="20 % slope, facing uphill")
        grid_and_legend(axs, fontsize=7)
        return fig

    return CheckResult(
        "low_speed",
        "Low speed: standstill, kinematic circles, hill hold, roll-back",
        "kinematic single track (r = u tan δ / L, CoG radius √(b² + (L/tan δ)²)); static friction holds the car "
        "(docs/reference/equations.md#longitudinal-motion); roll-back a = −g (sin α − f cos α) · m / m_app (eq. 1-15, "
        "1-16, docs/reference/equations.md#final-drive)",
        [
            "standstill and hold 1e-9 m: docs/reference/equations.md#zero-speed, #longitudinal-motion require exact "
            "rest, so anything above rounding is a defect;",
            f"circles ±{100 * circle_tol:.2f} %: at 1 m/s the blend of docs/reference/equations.md#zero-speed still "
            f"gives the dynamic model a "
            "share, but the dynamic single track differs from the kinematic one there only by K u²/L (plus "
            "F_x1/C_α1 with front drive), plus 0.05 % for the circle fit;",
            "roll-back ±0.01 %: the reference includes the speed terms (at 0.5 m/s they are 1e-4 of a); the "
            "remainder is rounding.",
        ],
        metrics,
        plot,
        notes,
    )


# ---- 7. ISO 3888-1 double lane change, closed loop ------------------------------------------------
def check_lane_change(ctx: Context) -> CheckResult:
    car = _car(ctx)
    dlc = DoubleLaneChange(car.track + 0.30)
    metrics = []
    runs = {}
    for kmh in (60.0, 80.0):
        v = kmh * KMH
        x0 = -60.0
        duration = round((dlc.length - x0 + 40.0) / v, 1)
        res = ctx.run(
            f"iso3888_{kmh:g}",
            duration,
            _cruise_inputs(v),
            {"vx_mps": v, "x_m": x0, "gear": _gear_for(car, v)},
            path=dlc.path(),
        )
        hits = dlc.cones_hit(res["x_m"], res["y_m"], np.radians(res["heading_deg"]), car.a, car.b)
        through = (res["x_m"] > -5.0) & (res["x_m"] < dlc.length + 5.0)
        ay_peak = float(np.max(np.abs(res["ay_mps2"][through])))
        runs[kmh] = (res, hits, ay_peak)
        clear = dlc.clearance(res["x_m"][::10], res["y_m"][::10], np.radians(res["heading_deg"][::10]), car.a, car.b)
        metrics.append(Metric(f"cones hit at {kmh:g} km/h", 0.0, float(len(hits)), 0.0, "", "max"))
        metrics.append(Metric(f"smallest clearance body–cone at {kmh:g} km/h", 0.0, clear, 0.0, "m", "min"))
        metrics.append(
            Metric(f"peak lateral acceleration at {kmh:g} km/h (≤ μ g)", car.mu * car.g, ay_peak, 0.0, "m/s²", "max")
        )

    def plot(plt):
        fig, axs = plt.subplots(2, 1, figsize=(12, 7))
        cx, cy = dlc.cones()
        axs[0].plot(cx, cy, "^", color="orange", ms=5, label="cones (ISO 3888-1)")
        px, py = np.asarray(dlc.path()).T
        axs[0].plot(px, py, "k--", lw=0.8, label="driver's reference path")
        for kmh, (res, hits, ay_peak) in runs.items():
            axs[0].plot(res["x_m"], res["y_m"], "-", label=f"model CoG at {kmh:g} km/h, {len(hits)} cones hit")
            axs[1].plot(res["x_m"], res["ay_mps2"], "-", label=f"{kmh:g} km/h, peak {ay_peak:.2f} m/s²")
        axs[0].set_xlim(-10, dlc.length + 10)
        axs[0].set_ylabel("y [m]")
        axs[0].set_title("ISO 3888-1 double lane change, path-following driver")
        axs[1].axhline(car.mu * car.g, color="0.5", ls="--", label="friction limit μ g")
        axs[1].axhline(-car.mu * car.g, color="0.5", ls="--")
        axs[1].set_xlim(-10, dlc.length + 10)
        axs[1].set_xlabel("x [m]")
        axs[1].set_ylabel("lateral acceleration [m/s²]")
        grid_and_legend(axs, fontsize=8, loc="upper right")
        return fig

    return CheckResult(
        "lane_change",
        "ISO 3888-1 double lane change, closed loop",
        f"cone layout of ISO 3888-1 for a {dlc.width:.2f} m wide car (lanes {dlc.width_a:.2f} / {dlc.width_b:.2f} / "
        f"{dlc.width_c:.2f} m, 3.5 m offset); the car's body ({dlc.overhang:.2f} m overhangs) must not touch a cone; "
        "lateral acceleration within the friction limit",
        [
            "zero cones: the standard's pass criterion; peak a_y ≤ μ g: a single-track car cannot exceed its "
            "friction (a higher value would be a force error)."
        ],
        metrics,
        plot,
    )


# ---- 8. the report's test drives (docs/reference/scenarios.md#test-drives) -------------------------------------------
def _speed_at(res, t: float) -> float:
    return float(np.interp(t, res["time_s"], res["vx_mps"]))


def _report_rows(name: str, res, car: theory.Car, tag: str) -> list[tuple[Metric, float | None]]:
    """The report's figures (docs/reference/scenarios.md#test-drives) for one drive, each with an estimate from the
    parameters alone (None where there is none): bands of +-10 % around the values read off
    the report's figures."""
    t = res["time_s"]
    v = res["vx_mps"]
    rows = []
    if name == "test1":
        stop = np.nonzero((v == 0.0) & (t > 55.0))[0]
        v21 = _speed_at(res, 21.0)
        est60 = float(theory.coast_down(car, v21, 39.0, np.array([39.0]))[0])
        ay_est = math.radians(2.0) * car.steady_gains(_speed_at(res, 31.0))[1]
        rows += [
            (
                Metric(f"{tag}: speed at 20 s (report ≈ 18 m/s)", (16.2, 19.8), _speed_at(res, 20.0), 0, "m/s", "band"),
                None,
            ),
            (
                Metric(
                    f"{tag}: speed at 60 s (report ≈ 8.7 m/s)", (7.83, 9.57), _speed_at(res, 60.0), 0, "m/s", "band"
                ),
                est60,
            ),
            (
                Metric(
                    f"{tag}: stopped at (report ≈ 65 s)",
                    (63.0, 67.0),
                    float(t[stop[0]]) if stop.size else float("nan"),
                    0,
                    "s",
                    "band",
                ),
                None,
            ),
            (
                Metric(
                    f"{tag}: peak |a_y| after the 2° step (report < 2.5 m/s²)",
                    2.5,
                    float(np.max(np.abs(res["ay_mps2"]))),
                    0.0,
                    "m/s²",
                    "max",
                ),
                ay_est,
            ),
        ]
    elif name == "test2":
        amp = math.radians(5.0 / car.steering_ratio)
        ay_est = amp * car.steady_gains(_speed_at(res, 31.0))[1]
        rows.append(
            (
                Metric(
                    f"{tag}: peak |a_y| of the sine steer (report ±0.7 m/s²)",
                    (0.63, 0.77),
                    float(np.max(np.abs(res["ay_mps2"][(t > 30) & (t < 60)]))),
                    0,
                    "m/s²",
                    "band",
                ),
                ay_est,
            )
        )
    else:
        # at the report's own stop (65 s) the pedal ramp (60 -> 70 s) is at 0.5: rear brake = 0.5 mu_b2 F_z2
        pedal = 0.5
        ax = -pedal * car.brake_r * car.g
        fz2 = car.m * car.g * car.a / car.L + car.m * ax * car.h / car.L
        fx_min_est = -pedal * car.brake_r * fz2 / 1000.0
        w = np.linspace(car.fl_speed[0], car.w_max, 400)
        fx_max_est = max(0.85 * car.full_load(x) for x in w) * car.ratios[0] * car.i_fd * car.eta / car.r / 1000.0
        rows += [
            (
                Metric(
                    f"{tag}: lowest rear F_x (report ≈ −4.5 kN)",
                    (-4.95, -4.05),
                    float(np.min(res["fx_rear_n"])) / 1000.0,
                    0,
                    "kN",
                    "band",
                ),
                fx_min_est,
            ),
            (
                Metric(
                    f"{tag}: highest rear F_x (report ≈ +8 kN)",
                    (7.2, 8.8),
                    float(np.max(res["fx_rear_n"])) / 1000.0,
                    0,
                    "kN",
                    "band",
                ),
                fx_max_est,
            ),
        ]
    return rows


def check_report_drives(ctx: Context) -> CheckResult:
    from ..simulation import simulate

    names = ("test1",) if ctx.quick else ("test1", "test2", "test3")
    thesis = theory.Car.from_vehicle(ctx.vehicle, "thesis")
    runs = {}
    for name in names:
        for variant in ("thesis", "default"):
            runs[(name, variant)] = simulate(name, vehicle=ctx.vehicle, variant=variant, dt=ctx.dt)
    metrics = []
    notes = []
    # binding: the thesis variant's own physics on these drives, against the references
    th1 = runs[("test1", "thesis")]
    v21 = _speed_at(th1, 21.0)
    t_roll = np.linspace(0.0, 9.0, 10)
    est = theory.coast_down(thesis, v21, 9.0, t_roll)
    meas = np.array([_speed_at(th1, 21.0 + x) for x in t_roll])
    metrics.append(
        Metric(
            "test1, thesis: roll-out 21 → 30 s against eq. 1-17 (m_app = m)",
            float(est[-1]),
            float(meas[-1]),
            1e-3,
            "m/s",
            "rel",
        )
    )
    v40 = _speed_at(th1, 40.0)
    _, a_gain = thesis.steady_gains(v40)
    ay_ref = math.radians(2.0) * a_gain
    c1, _ = thesis.cornering_stiffness(v40)
    alpha = thesis.m * ay_ref * thesis.b / thesis.L / c1
    deficit = thesis.mf_linear_deficit(True, alpha)
    ay40 = float(np.interp(40.0, th1["time_s"], th1["ay_mps2"]))
    ay_tol = _gain_tolerance(thesis, v40, deficit) + 1e-3
    metrics.append(
        Metric("test1, thesis: a_y at 40 s (2° steer) against u²δ/(L + K u²)", ay_ref, ay40, ay_tol, "m/s²", "rel")
    )
    # advisory: the report's figures
    for name in names:
        for variant in ("thesis", "default"):
            car = thesis if variant == "thesis" else theory.Car.from_vehicle(ctx.vehicle, "default")
            for m, estimate in _report_rows(name, runs[(name, variant)], car, f"{name}, {variant}"):
                m.advisory = True
                metrics.append(m)
                if estimate is not None:
                    inside = (m.band[0] <= estimate <= m.band[1]) if m.kind == "band" else estimate <= m.value
                    notes.append(
                        f"{m.name}: estimate from the parameters alone {estimate:.3g} {m.unit} — "
                        f"{'consistent with' if inside else 'itself outside'} the report's figure"
                    )

    def plot(plt):
        panels = (
            ("vx_mps", "speed [m/s]"),
            ("ay_mps2", "lateral acceleration [m/s²]"),
            ("yaw_rate_dps", "yaw rate [deg/s]"),
            ("fx_rear_n", "rear longitudinal force [N]"),
        )
        fig, axs = plt.subplots(len(panels), len(names), figsize=(5.5 * len(names), 11), squeeze=False)
        bands = {
            ("test1", "vx_mps"): [(20.0, 16.2, 19.8), (60.0, 7.83, 9.57)],
            ("test2", "ay_mps2"): [(45.0, 0.63, 0.77), (45.0, -0.77, -0.63)],
            ("test3", "fx_rear_n"): [(15.0, 7200.0, 8800.0), (65.0, -4950.0, -4050.0)],
        }
        for j, name in enumerate(names):
            for i, (col, label) in enumerate(panels):
                ax = axs[i][j]
                for variant, style in (("thesis", "-"), ("default", "--")):
                    res = runs[(name, variant)]
                    ax.plot(res["time_s"], res[col], style, lw=1.0, label=f"{variant} variant")
                for k, (tc, lo, hi) in enumerate(bands.get((name, col), [])):
                    ax.errorbar(
                        [tc],
                        [(lo + hi) / 2],
                        yerr=[[(hi - lo) / 2], [(hi - lo) / 2]],
                        fmt="s",
                        color="k",
                        capsize=4,
                        label="report (docs/reference/scenarios.md#test-drives), ±10 %" if k == 0 else None,
                    )
                ax.set_ylabel(label)
                ax.grid(True)
                if i == 0:
                    ax.set_title(f"report {name.replace('test', 'test ')}")
                ax.legend(fontsize=7)
                if i == len(panels) - 1:
                    ax.set_xlabel("time [s]")
        fig.suptitle("The report's test drives: thesis variant solid, default dashed, report's figures ■")
        fig.tight_layout()
        return fig

    return CheckResult(
        "report_drives",
        "The report's test drives (thesis variant vs the report, docs/reference/scenarios.md#test-drives)",
        "what the report's figures show (docs/reference/scenarios.md#test-drives): test 1 ≈ 18 m/s by 20 s, ≈ 8.7 m/s "
        "at 60 s, stopped ≈ 65 s, "
        "a_y < 2.5 m/s²; test 2 a_y within ±0.7 m/s²; test 3 rear F_x between ≈ −4.5 kN and +8 kN. Binding: "
        "the thesis variant on test 1 against eq. 1-17 and the linear single track",
        [
            "report bands ±10 % (±2 s for the stop) around the values read off its figures; they are advisory "
            "(shown, not counted): docs/reference/scenarios.md#test-drives calls them plausibility bands, and each "
            "note gives an estimate from the "
            "parameters alone that shows whether the report's figure can be met at all;",
            f"roll-out ±0.1 %: O(dt) only; a_y ±{100 * ay_tol:.2f} %: the Magic Formula is "
            f"{100 * deficit:.1f} % below its linearisation at this slip angle ({math.degrees(alpha):.2f}°), which "
            "acts on the understeer term K u²/(L + K u²) of the gain, plus 0.2 % for the slowly falling speed.",
        ],
        metrics,
        plot,
        notes,
    )


# ---- 9. step size --------------------------------------------------------------------------------
STEPS = (0.001, 0.002, 0.005, 0.01)


def _events(res) -> int:
    """Discrete events of a run: gear and clutch-state changes, stops and starts."""
    n = int(np.count_nonzero(np.diff(res["gear"])) + np.count_nonzero(np.diff(res["clutch_state"])))
    return n + int(np.count_nonzero(np.diff((res["vx_mps"] == 0.0).astype(int))))


def check_step_size(ctx: Context) -> CheckResult:
    names = ("test1",) if ctx.quick else ("test1", "test3")
    steps = (0.001, 0.01) if ctx.quick else STEPS
    runs = {}
    metrics = []
    for name in names:
        for dt in steps:
            runs[(name, dt)] = ctx.run_builtin(name, dt)
    mu_g = _car(ctx).mu * _car(ctx).g
    wheels = _car(ctx).pac is not None
    for name in names:
        base = runs[(name, steps[0])]
        tb = base["time_s"]
        r_acc = float(np.max(np.abs(base["yaw_acc_dps2"])))
        v_max = float(np.max(np.abs(base["vx_mps"])))
        n_ev = _events(base)
        diffs = {}
        for dt in steps[1:]:
            res = runs[(name, dt)]
            t = res["time_s"]
            lag = dt - steps[0]
            dv = float(np.max(np.abs(res["vx_mps"] - np.interp(t, tb, base["vx_mps"]))))
            dr = float(np.max(np.abs(res["yaw_rate_dps"] - np.interp(t, tb, base["yaw_rate_dps"]))))
            dpos = float(math.hypot(res["x_m"][-1] - base["x_m"][-1], res["y_m"][-1] - base["y_m"][-1]))
            ms = 1000 * dt
            diffs[dt] = (dv, dr, dpos)
            metrics.append(Metric(f"{name} at {ms:g} ms: largest speed difference", 0.0, dv, mu_g * lag, "m/s", "max"))
            metrics.append(
                Metric(f"{name} at {ms:g} ms: largest yaw-rate difference", 0.0, dr, r_acc * lag, "deg/s", "max")
            )
            metrics.append(
                Metric(f"{name} at {ms:g} ms: final position difference", 0.0, dpos, v_max * lag * n_ev, "m", "max")
            )
        if len(steps) >= 3:
            lo, hi = steps[1], steps[-1]
            ratio = math.log((hi - steps[0]) / (lo - steps[0]))
            for i, what in ((1, "yaw rate"),):
                a_, b_ = diffs[lo][i], diffs[hi][i]
                order = math.log(b_ / a_) / ratio if a_ > 0 and b_ > 0 else float("nan")
                label = f"{name}: order of convergence of the {what} difference ({1000 * lo:g} → {1000 * hi:g} ms)"
                if wheels:
                    # the wheel-tyre loop (omega_n up to 150 rad/s, backward Euler) is past its asymptotic
                    # range at 5 and 10 ms (omega_n dt ~ 1): there the error grows faster than dt
                    metrics.append(Metric(label, (0.9, 2.0), order, 0.0, "", "band"))
                else:
                    metrics.append(Metric(label, 1.0, order, 0.1, "", "abs"))

    def plot(plt):
        fig, axs = plt.subplots(2, len(names), figsize=(7 * len(names), 7), squeeze=False)
        for j, name in enumerate(names):
            base = runs[(name, steps[0])]
            for dt in steps:
                res = runs[(name, dt)]
                style = "--" if dt == steps[0] else "-"
                axs[0][j].plot(res["time_s"], res["vx_mps"], style, lw=1.0, label=f"dt = {1000 * dt:g} ms")
                if dt != steps[0]:
                    axs[1][j].plot(
                        res["time_s"],
                        res["yaw_rate_dps"] - np.interp(res["time_s"], base["time_s"], base["yaw_rate_dps"]),
                        "-",
                        lw=1.0,
                        label=f"dt = {1000 * dt:g} ms − 1 ms",
                    )
            axs[0][j].set_ylabel("speed [m/s]")
            axs[1][j].set_ylabel("yaw-rate difference to 1 ms [deg/s]")
            axs[1][j].set_xlabel("time [s]")
            axs[0][j].set_title(f"{name} at each step (1 ms dashed = reference)")
            grid_and_legend(axs[:, j], fontsize=7)
        return fig

    return CheckResult(
        "step_size",
        "Step size: the same drives at 1, 2, 5 and 10 ms",
        "the same drive at dt = 1 ms",
        [
            "bounds from the step itself, growing with (dt − 1 ms): the speed can differ by what the largest "
            "acceleration (μ g) does in that time, the yaw rate by the largest yaw acceleration of the 1 ms run "
            "times that time (an input or event sampled one step later), the final position by the top speed times "
            "that time for each discrete event (gear, clutch, stop) of the drive; the order of convergence of the "
            "yaw rate (smooth steer inputs: how its difference grows from 2 to 10 ms) must be that of "
            "semi-implicit Euler, 1 ± 0.1 (speed and position are dominated by events that move by whole steps, "
            "so their order is not a property of the integrator). With wheel spin states: between 0.9 and 2, "
            "since the stiff wheel-tyre loop (backward Euler, omega_n dt near 1 at 10 ms) is outside its "
            "asymptotic range at the larger steps, where its error grows faster than dt."
        ],
        metrics,
        plot,
    )


# ---- PAC2002 tyre forces against an independent evaluation -----------------------------------
TYRE_TOL = 1e-9  # of mu F_z: the same equations in two arrangements agree to rounding (~1e-15)


def _tyre_grid(quick: bool):
    kappa = np.array(
        [-1.0, -0.15, -0.02, 0.0, 1e-5, 0.02, 0.1, 0.5]
        if quick
        else [-1.0, -0.3, -0.15, -0.05, -0.01, -1e-5, 0.0, 1e-5, 0.005, 0.02, 0.1, 0.2, 0.5, 1.0]
    )
    alpha_deg = np.array(
        [-80.0, -8.0, -0.5, 0.0, 1e-4, 2.0, 12.0, 30.0]
        if quick
        else [-85, -60, -20, -8, -3, -0.5, -1e-4, 0, 1e-4, 0.3, 2, 5, 12, 30, 60, 89]
    )
    fz_scale = np.array([0.1, 1.0, 3.5] if quick else [0.07, 0.6, 1.0, 1.5, 2.3, 3.5])
    mus = (0.1, 1.0) if quick else (0.1, 0.3, 0.6, 1.0, 1.3)
    return kappa, np.radians(alpha_deg), fz_scale, mus


def check_tyre_forces(ctx: Context) -> CheckResult:
    from ..physics import pac2002 as pk
    from . import pac2002_reference as ref

    tm = ctx.vehicle.tyre_model
    if tm is None:
        raise ValueError(f"vehicle {ctx.vehicle.name}: no PAC2002 tyre model to check (tyre_model is None)")
    car = _car(ctx)
    static = {"front": car.m * car.g * car.b / car.L, "rear": car.m * car.g * car.a / car.L}
    kappa, alpha, fz_scale, mus = _tyre_grid(ctx.quick)
    kk, aa = np.meshgrid(kappa, alpha)
    metrics = []
    for axle, coeffs in (("front", tm.front), ("rear", tm.rear)):
        c = np.array([coeffs[n] for n in pk.NAMES])
        worst = np.zeros(6)
        for fz in fz_scale * static[axle]:
            for mu in mus:
                r = ref.axle(coeffs, kk, aa, fz, mu)
                for idx in np.ndindex(kk.shape):
                    k, a = float(kk[idx]), float(aa[idx])
                    fx, fy, mz = pk.axle_forces(k, a, fz, mu, c, 0)
                    s = mu * fz
                    err = (
                        abs(pk.axle_fx0(k, fz, mu, c, 0) - r[3][idx]) / s,
                        abs(pk.axle_fy0(a, fz, mu, c, 0) - r[4][idx]) / s,
                        abs(fx - r[0][idx]) / s,
                        abs(fy - r[1][idx]) / s,
                        abs(mz - r[2][idx]) / (s * coeffs["UNLOADED_RADIUS"]),
                        math.hypot(fx, fy) / (r[5][idx] * fz),
                    )
                    worst = np.maximum(worst, err)
        for i, what in enumerate(("pure F_x0", "pure F_y0", "combined F_x", "combined F_y")):
            metrics.append(Metric(f"{axle}: {what}, largest difference / (mu F_z)", 0.0, worst[i], TYRE_TOL, "", "max"))
        metrics.append(Metric(f"{axle}: M_z, largest difference / (mu F_z R_0)", 0.0, worst[4], TYRE_TOL, "", "max"))
        metrics.append(Metric(f"{axle}: largest |F| / (mu_peak F_z) on the grid", 1.0, worst[5], 1e-12, "", "max"))

    def plot(plt):
        c = np.array([tm.front[n] for n in pk.NAMES])
        fz = static["front"]
        fig, axs = plt.subplots(1, 2, figsize=(12, 4.5))
        al = np.radians(np.linspace(-30, 30, 241))
        for k in (0.0, 0.05, 0.15):
            axs[0].plot(np.degrees(al), [pk.axle_forces(k, a, fz, 1.0, c, 0)[1] for a in al], "-", label=f"kappa {k:g}")
            axs[0].plot(np.degrees(al), ref.axle(tm.front, k, al, fz, 1.0)[1], "--", color="k", lw=0.8)
        ks = np.linspace(-0.5, 0.5, 241)
        for a_deg in (0.0, 4.0, 10.0):
            a = math.radians(a_deg)
            axs[1].plot(ks, [pk.axle_forces(k, a, fz, 1.0, c, 0)[0] for k in ks], "-", label=f"alpha {a_deg:g} deg")
            axs[1].plot(ks, ref.axle(tm.front, ks, a, fz, 1.0)[0], "--", color="k", lw=0.8)
        axs[0].set_xlabel("slip angle [deg]")
        axs[0].set_ylabel("front axle F_y [N]")
        axs[1].set_xlabel("slip ratio kappa")
        axs[1].set_ylabel("front axle F_x [N]")
        grid_and_legend(axs, fontsize=7)
        fig.suptitle("PAC2002 front axle at the static load, mu = 1 (model solid, reference dashed)")
        return fig

    return CheckResult(
        "tyre_forces",
        "Tyres: PAC2002 pure and combined slip against an independent evaluation",
        "the PAC2002 (MF 5.2) equations written again in numpy, one tyre plus its explicit mirror image",
        [
            "both sides evaluate the same equations from the same coefficients in different arrangements "
            "(series and trigonometric identities in the model, plain atan/sin/cos here), so they agree to "
            f"rounding, about 1e-15 of mu F_z; {TYRE_TOL:g} leaves room for libm differences. The grid covers "
            "kappa from -1 to 1, slip angles to about 90 deg, 0.07 to 3.5 times the static axle load (past FZMAX) "
            "and road "
            "friction 0.1 to 1.3; the force bound mu_peak F_z uses the reference's own peak D + |S_V|."
        ],
        metrics,
        plot,
        [f"tyres: {tm.source}"],
    )


ALL_CHECKS = (
    check_steady_state,
    check_understeer_ramp,
    check_step_steer,
    check_coast_down,
    check_acceleration,
    check_braking,
    check_low_speed,
    check_lane_change,
    check_report_drives,
    check_step_size,
    check_tyre_forces,
    check_wheels,
    check_limit_balance,
    check_shifts,
    check_engine_restarts,
    check_relaxation,
) + MOTION_CHECKS
