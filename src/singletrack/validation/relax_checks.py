"""Validation of the tyres' transient forces on the wheel model (docs/tyres.md "Transient forces").

References use no model code but the lag's own step function: the analytic first-order lag
1 - exp(-v t / sigma_alpha) with sigma_alpha from the tyre file's PTY1, PTY2 and FNOMIN
(:func:`.pac2002_reference.lateral_relaxation_length`); the PAC2002 curve restated in numpy at
the driven wheels' kinematic slip (omega r - u) / u, the slip a sliding tyre works at; and the sign
of a_x at full throttle once a launch's clutch has locked.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import T, pack, tyre_offset
from ..physics import pac2002, wheels
from . import pac2002_reference as ref
from .core import CheckResult, Context, Metric, clutch_context, grid_and_legend

STEPS = (0.001, 0.01)
#: the lag's step response: patch speed [m/s] and length [s]
LAG_SPEED = 20.0
LAG_S = 0.3
#: the ice patch: a steady corner at 15 m/s, both axles on mu = 0.1 from 2 s to 3 s
ICE_MU = 0.1
ICE_ON, ICE_OFF = 2.0, 3.0
#: sliding traction is compared on rows whose kinematic slip is at least this, above this speed
SLIDE_SLIP = 2.0
SLIDE_SPEED = 2.0
RPM = math.pi / 30.0


def skip(ctx: Context) -> str | None:
    """Why the check does not apply to this context, or None."""
    if ctx.variant != "default" or ctx.vehicle.tyre_model is None:
        return "the thesis variant has no wheel spin states and no tyre transients"
    return None


def _static_loads(v) -> tuple[float, float]:
    m, g, L, a = v["body.mass_kg"], v["environment.gravity_mps2"], v["body.wheelbase_m"], v["body.cg_to_front_axle_m"]
    return m * g * (L - a) / L, m * g * a / L


def lag_error(sigma: float, dt: float) -> float:
    """Largest |error| of the compiled lag's values after each step against the analytic unit
    step response at patch speed LAG_SPEED on ``sigma`` [m]."""
    n = int(round(LAG_S / dt))
    ends = np.empty(n)
    f = 0.0
    for k in range(n):
        f, _ = wheels.relaxation_lag(f, 1.0, LAG_SPEED, sigma, dt)
        ends[k] = f
    exact = 1.0 - np.exp(-LAG_SPEED / sigma * dt * np.arange(1, n + 1))
    return float(np.max(np.abs(ends - exact)))


def ice_inputs() -> dict:
    patch = [[0.0, 0.0], [ICE_ON, 0.0], [ICE_ON, ICE_MU], [ICE_OFF, ICE_MU], [ICE_OFF, 0.0]]
    return {
        "steer_deg": 3.2,
        "target_speed_mps": 15.0,
        "gear_type_switch": 1,
        "automatic_gear": 6,
        "road_friction_front": patch,
        "road_friction_rear": patch,
    }


def ice_recovery(res, dt: float) -> tuple[float, float]:
    """(share of a_y's recovery in the first row off the ice, time to 90 % of it [s])."""
    t = res["time_s"]
    ay = res["ay_mps2"]
    k = int(np.searchsorted(t, ICE_OFF - 0.5 * dt))
    lo = float(ay[k - 1])
    hi = float(ay[int(np.searchsorted(t, ICE_OFF + 0.3))])
    share = (ay[k:] - lo) / (hi - lo)
    return float(share[0]), float(t[k + int(np.argmax(share >= 0.9))] - t[k] + dt)


def launch_inputs(tcs_clutch_s: float = 0.5) -> dict:
    return {
        "manual_gear_stick": 1,
        "throttle_pedal": 1.0,
        "clutch_pedal": [[0, 1], [tcs_clutch_s, 1], [tcs_clutch_s + 0.01, 0]],
    }


def check_relaxation(ctx: Context) -> CheckResult:
    ctx, locked_note = clutch_context(ctx)
    key, title = "relaxation", "Tyre transients: lateral relaxation, sliding traction, TCS launch"
    why = skip(ctx)
    if why:
        return CheckResult(key, title, "-", [], [], None, [why])
    veh = ctx.vehicle
    v = veh.values
    tm = veh.tyre_model
    if tm is None:
        raise ValueError(f"vehicle {veh.name}: no PAC2002 tyre model to check (tyre_model is None)")
    p, tab = pack(veh)
    flat = tab.reshape(tab.size)
    mu_road = v["environment.road_friction"]
    metrics: list[Metric] = []
    sigmas = {}
    axles = (("front", T.TYRE_FRONT, tm.front), ("rear", T.TYRE_REAR, tm.rear))
    for (axle, row, coeffs), fz in zip(axles, _static_loads(v), strict=True):
        model = pac2002.lateral_relaxation_length(fz, flat, tyre_offset(row))
        sigmas[axle] = float(ref.lateral_relaxation_length(coeffs, 0.5 * fz))
        metrics.append(
            Metric(f"sigma_alpha of the {axle} tyres at the static load", sigmas[axle], model, 1e-12, "m", "rel")
        )
    # the driven tyres' sliding curve as the model has it: no F_x shifts at zero slip (docs/model.md)
    driven = "rear" if v["final_drive.driven_axle"] == "rear" else "front"
    curve = {**(tm.rear if driven == "rear" else tm.front), **{k: 0.0 for k in ("PHX1", "PHX2", "PVX1", "PVX2")}}
    r_w = v["wheels.dynamic_radius_m"]
    traces = {}
    for dt in STEPS:
        tag = f"dt {dt * 1e3:g} ms"
        err = lag_error(sigmas["front"], dt)
        metrics.append(Metric(f"{tag}: lateral lag, each step vs 1 - exp(-v t / sigma)", 0.0, err, 1e-12))
        ice = ctx.run("ice_patch", 3.6, ice_inputs(), {"vx_mps": 15.0, "gear": 3}, dt=dt)
        first, t90 = ice_recovery(ice, dt)
        tau = sigmas["front"] / 15.0
        metrics.append(
            Metric(f"{tag}: off the ice, share of a_y's recovery in the first row", 0.5, first, 0.0, "", "max"),
        )
        metrics.append(Metric(f"{tag}: off the ice, a_y back to 90 % within", 3.0 * tau, t90, 0.0, "s", "max"))
        dump = ctx.run_with(veh, "clutch_dump", 1.5, launch_inputs(), None, {"tcs": False}, dt)
        u = dump["vx_mps"]
        slip = (dump[f"wheel_speed_{driven}_rpm"] * RPM * r_w - u) / np.maximum(u, 1e-9)
        sel = (u >= SLIDE_SPEED) & (slip >= SLIDE_SLIP)
        fz = dump[f"fz_{driven}_n"][sel]
        pac = ref.axle(curve, slip[sel], np.zeros(int(sel.sum())), fz, mu_road)[0]
        dev = float(np.max(np.abs(dump[f"fx_{driven}_n"][sel] - pac) / fz)) if sel.any() else math.inf
        metrics.append(
            Metric(
                f"{tag}: clutch dump, |F_x - PAC2002 at the kinematic slip| / F_z (slip >= 2)",
                0.0,
                dev,
                0.01,
                "",
                "max",
            )
        )
        launch = ctx.run_with(veh, "tcs_launch", 2.5, launch_inputs(), None, {"tcs": True}, dt)
        t = launch["time_s"]
        locked = (launch["clutch_state"] == 2) & (t > 0.5)
        t_lock = float(t[int(np.argmax(locked))]) if locked.any() else math.inf
        after = t >= t_lock
        ax_min = float(np.min(launch["ax_mps2"][after])) if after.any() else -math.inf
        metrics.append(
            Metric(f"{tag}: TCS launch, lowest a_x once the clutch has locked", 0.0, ax_min, 0.0, "m/s^2", "min")
        )
        stood = (launch[f"wheel_speed_{driven}_rpm"] == 0.0) & (launch["vx_mps"] > 0.5)
        metrics.append(
            Metric(
                f"{tag}: TCS launch, time the driven wheels stand while the car rolls",
                0.0,
                float(stood.sum()) * dt,
                0.0,
                "s",
                "max",
            )
        )
        traces[dt] = (ice, dump, launch, sel, pac)

    def plot(plt):
        fig, axs = plt.subplots(1, 3, figsize=(14, 4.2))
        for dt, (ice, dump, launch, sel, pac) in traces.items():
            lab = f"dt {dt * 1e3:g} ms"
            w = (ice["time_s"] > ICE_OFF - 0.05) & (ice["time_s"] < ICE_OFF + 0.15)
            axs[0].step(ice["time_s"][w], ice["ay_mps2"][w], where="post", label=lab)
            fz = dump[f"fz_{driven}_n"][sel]
            axs[1].plot(dump["time_s"][sel], dump[f"fx_{driven}_n"][sel] / fz, label=f"model, {lab}")
            axs[1].plot(dump["time_s"][sel], pac / fz, "k--", lw=0.8)
            axs[2].plot(launch["time_s"], launch["ax_mps2"], label=lab)
        axs[0].set(xlabel="time [s]", ylabel="a_y [m/s^2]", title="off the ice patch at 3 s")
        axs[1].set(xlabel="time [s]", ylabel=f"F_x / F_z {driven}", title="clutch dump: model vs PAC2002 (dashed)")
        axs[2].set(xlabel="time [s]", ylabel="a_x [m/s^2]", title="TCS launch, full throttle")
        grid_and_legend(axs, fontsize=7)
        return fig

    return CheckResult(
        key,
        title,
        "analytic first-order lag on sigma_alpha(F_z) from the tyre file; PAC2002 restated in numpy at the "
        "wheel's kinematic slip; a_x >= 0 at full throttle",
        [
            "the lag is solved exactly for a steady force, so its step response matches the analytic one to "
            "rounding at any step; sigma_alpha is the same formula (sin(2 atan q) written 2q / (1 + q^2) in the "
            "model). Off the ice the side force must build over its relaxation length, not in one step: at most "
            "half the recovery in the first row, and 90 % within 3 sigma_alpha / u (the secant-scaled lag is "
            "faster than the linear one near the peak). A sliding tyre works at the wheel's kinematic slip: "
            "1 % of F_z covers the transient of a slip that changes by a few per cent a step and the lateral "
            "load transfer of a straight run. After a launch's clutch locks, the driveline on the tyres' carcass "
            "spring must not shunt the car backwards at full throttle, and the TCS brake must not stop the "
            "rolling car's driven wheels."
        ],
        metrics,
        plot,
        locked_note,
    )
