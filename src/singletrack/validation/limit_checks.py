"""Validation of the limit balance on the wheel model (docs/model.md "Limit balance").

The reference is the steady-state limit of a single track with load-sensitive axles
(:func:`.theory.lateral_limit`): each axle's largest side force with its tyres at their loads
after the lateral load transfer, from the independent numpy evaluation of the PAC2002
formulas (:mod:`.pac2002_reference`), over that axle's share of m a_y. No model code.
"""

from __future__ import annotations

import math

import numpy as np

from . import theory
from .core import CheckResult, Context, Metric, grid_and_legend

STEPS = (0.001, 0.01)
#: the slow ramp: constant speed, road wheel 0 -> RAMP_DEG over RAMP_S
RAMP_SPEED = 80.0 / 3.6
RAMP_DEG = 20.0
RAMP_S = 20.0
#: the highest gear the automatic may take (4th at 80 km/h: no kickdown while the ramp runs)
RAMP_GEAR = 4
#: the issue's drive: coasting at 80 km/h, the road wheel stepped to 6 deg (1.5 x the limit steer)
STEP_SPEED = 80.0 / 3.6
STEP_DEG = 6.0
STEP_S = 3.0
BETA_MAX_DEG = 10.0


def ramp_inputs() -> dict:
    """Cruise at RAMP_SPEED in D, the road wheel ramped from 1 s on."""
    return {
        "target_speed_mps": RAMP_SPEED,
        "gear_type_switch": 1,
        "automatic_gear": RAMP_GEAR,
        "steer_deg": [[0.0, 0.0], [1.0, 0.0], [1.0 + RAMP_S, RAMP_DEG]],
    }


def step_inputs() -> dict:
    """Coasting with the clutch pressed, the road wheel stepped at 0.2 s."""
    return {"clutch_pedal": 1.0, "steer_deg": [[0.0, 0.0], [0.2, 0.0], [0.2, STEP_DEG]]}


def skip(ctx: Context) -> str | None:
    """Why the check does not apply to this context, or None."""
    if ctx.variant != "default" or ctx.vehicle.tyre_model is None:
        return "the thesis variant has no PAC2002 axles (its Magic Formula axles have no load transfer)"
    return None


def check_limit_balance(ctx: Context) -> CheckResult:
    key, title = "limit_balance", "Limit balance: understeer at the limit"
    reference = (
        "limit of a single track with load-sensitive axles: axle i's peak side force at its "
        "loads after the lateral transfer φ_i m a_y h / t_i (reference PAC2002 tyres), over m a_y w_i "
        "± J_z r' / L (the share a car still turning in at yaw acceleration r' puts on each axle)"
    )
    why = skip(ctx)
    if why is not None:
        return CheckResult(key, title, "-", [], [], None, [why])
    v = ctx.vehicle
    front, rear = theory.lateral_limit(v, RAMP_SPEED)
    metrics = [
        Metric("reference: the front axle sets the limit (a_y,lim front / rear)", 1.0, front / rear, 0.0, "", "max")
    ]
    traces = {}
    for dt in STEPS:
        ms = f"dt {dt * 1e3:g} ms"
        res = ctx.run(f"limit_ramp_{dt}", 1.0 + RAMP_S, ramp_inputs(), {"vx_mps": RAMP_SPEED, "gear": RAMP_GEAR}, dt=dt)
        ay = res["ay_mps2"]
        k = int(np.argmax(ay))
        at = (float(res["vx_mps"][k]), float(res["ax_mps2"][k]), math.radians(float(res["steer_deg"][k])))
        f_k, r_k = theory.lateral_limit(v, *at, yaw_acc=math.radians(float(res["yaw_acc_dps2"][k])))
        metrics.append(Metric(f"ramp, {ms}: peak a_y", min(f_k, r_k), float(ay[k]), 0.03, "m/s²", "rel"))
        # past the peak the front slides more than the rear: the car runs wide, it does not spin
        late = res["time_s"] >= res["time_s"][k]
        gap = float(np.min(np.abs(res["alpha_front_deg"][late]) - np.abs(res["alpha_rear_deg"][late])))
        metrics.append(Metric(f"ramp, {ms}: |α_front| − |α_rear| past the peak", 0.0, gap, 0.0, "deg", "min"))
        step = ctx.run(f"limit_step_{dt}", STEP_S, step_inputs(), {"vx_mps": STEP_SPEED}, dt=dt)
        beta = float(np.abs(step["beta_deg"]).max())
        metrics.append(Metric(f"step to {STEP_DEG:g}°, coasting, {ms}: max |β|", BETA_MAX_DEG, beta, 0.0, "deg", "max"))
        # a spinning car yaws faster than its path turns: r = a_y / u - beta'
        kin = float(np.abs(step["ay_mps2"][-1]) / step["vx_mps"][-1])
        r_end = math.radians(abs(float(step["yaw_rate_dps"][-1])))
        metrics.append(Metric(f"step, {ms}: yaw rate at {STEP_S:g} s over a_y / u", 1.0, r_end / kin, 0.1, "", "max"))
        traces[dt] = (res, step)

    def plot(plt):
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
        res, step = traces[0.001]
        a1.plot(res["steer_deg"], res["ay_mps2"], "-", label="model, slow ramp at 80 km/h")
        a1.axhline(front, ls="--", color="C1", label=f"front axle's limit {front:.2f} m/s²")
        a1.axhline(rear, ls=":", color="C2", label=f"rear axle's limit {rear:.2f} m/s²")
        a1.set_xlabel("road-wheel angle [deg]")
        a1.set_ylabel("lateral acceleration a_y [m/s²]")
        a2.plot(step["time_s"], step["beta_deg"], "-", label="β, step to 6° coasting at 80 km/h")
        a2.axhline(-BETA_MAX_DEG, ls="--", color="0.5", label=f"−{BETA_MAX_DEG:g}°")
        a2.set_xlabel("time [s]")
        a2.set_ylabel("body slip angle β [deg]")
        grid_and_legend((a1, a2), fontsize=8)
        fig.suptitle("Limit balance (wheel model, 1 ms)")
        return fig

    return CheckResult(
        key,
        title,
        reference,
        [
            "peak a_y ±3 %: the ramp is slow (1°/s road wheel), the reference takes the speed, a_x, steer and "
            "yaw acceleration of the peak's row and neglects the drive force's combined slip on the rear "
            "(not the limiting axle) and the transfer's one-step lag;",
            "|α_front| ≥ |α_rear| past the peak: understeer at the limit (the front saturates first);",
            f"the issue's drive holds a slide: |β| ≤ {BETA_MAX_DEG:g}° over {STEP_S:g} s and the yaw rate "
            "within 10 % of a_y / u (a spin yaws faster than the path turns).",
        ],
        metrics,
        plot,
    )
