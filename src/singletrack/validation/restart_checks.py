"""Validation of the engine's restarts (default variant, docs/model.md "Engine restarts").

References use no model code: the gear kinematics (an engine locked to the driven wheels turns
at wheel speed x gear ratio x final drive) and the start speed written out from the vehicle
file, max(stall speed, idle speed / 2). Each drive rolls in 2nd with the clutch pressed, the
engine off; the clutch is let in, with the key off (the wheels turn the engine) or on (a bump
start), at 1 ms and 10 ms; and at a walking pace the wheels turn the engine too slowly to fire.
"""

from __future__ import annotations

import numpy as np

from . import theory
from .core import CheckResult, Context, Metric, clutch_context

GEAR = 2
CLUTCH_IN_S = 0.05
KEY_ON_S = 0.05


def _start_speed_rpm(v) -> float:
    return max(float(v["engine.stall_speed_rpm"]), 0.5 * float(v["engine.idle_speed_rpm"]))


def _kinematic_rpm(car: theory.Car, res) -> np.ndarray:
    """Engine speed the driven wheels give through 2nd and the final drive [rpm]."""
    driven = "wheel_speed_rear_rpm" if car.driven_rear else "wheel_speed_front_rpm"
    return res[driven] * car.ratios[GEAR - 1] * car.i_fd


def _drive(ctx: Context, speed: float, key_on: bool, dt: float):
    """Rolling at ``speed`` in 2nd, the engine off, the clutch let in at CLUTCH_IN_S; with
    ``key_on`` the key comes on KEY_ON_S later (the starter's interlock refuses a start with
    the clutch released, so only the wheels can start it)."""
    key = [[0.0, 0.0], [CLUTCH_IN_S + KEY_ON_S, 0.0], [CLUTCH_IN_S + KEY_ON_S, 1.0]] if key_on else 0.0
    inputs = {
        "contact_key": key,
        "manual_gear_stick": GEAR,
        "clutch_pedal": [[0.0, 1.0], [CLUTCH_IN_S, 1.0], [CLUTCH_IN_S, 0.0]],
    }
    return ctx.run(f"restart_{speed:g}_{int(key_on)}", 2.0, inputs, {"vx_mps": speed, "gear": GEAR}, dt=dt)


def check_engine_restarts(ctx: Context) -> CheckResult:
    ctx, locked_note = clutch_context(ctx)
    v = ctx.vehicle.values
    if ctx.variant != "default":
        return CheckResult(
            "engine_restarts",
            "Engine restarts: turned by the wheels, bump start",
            "-",
            [],
            [],
            None,
            ["the thesis variant restarts only with the starter (the report's model)"],
        )
    start = _start_speed_rpm(v)
    car = theory.Car.from_vehicle(ctx.vehicle, ctx.variant)
    metrics: list[Metric] = []
    runs = {}
    for dt in (0.001, 0.01):
        tag = f"dt {dt * 1e3:g} ms"
        off = _drive(ctx, 5.0, False, dt)
        late = off["time_s"] >= 1.0
        kin = _kinematic_rpm(car, off)
        dev = float(np.max(np.abs(off["engine_speed_rpm"][late] / kin[late] - 1.0))) * 100.0
        metrics.append(
            Metric(f"{tag}, key off, clutch in at 5 m/s in 2nd: engine locked to the wheels", 0.0, dev, 0.2, "%", "max")
        )
        bump = _drive(ctx, 5.0, True, dt)
        running = bump["engine_running"] > 0.5
        first = int(np.argmax(running)) if running.any() else -1
        fired_at = float(bump["engine_speed_rpm"][first]) if first >= 0 else 0.0
        metrics.append(Metric(f"{tag}, bump start: engine speed when it fires", start, fired_at, 0.0, "rpm", "min"))
        below = bump["engine_speed_rpm"] < start
        metrics.append(
            Metric(f"{tag}, bump start: rows running below the start speed", 0.0, float(np.sum(running & below)), 0.0)
        )
        slow = _drive(ctx, 1.0, True, dt)
        metrics.append(
            Metric(
                f"{tag}, 1 m/s in 2nd: rows running (turned below the start speed)",
                0.0,
                float(slow["engine_running"].sum()),
                0.0,
            )
        )
        runs[dt] = (off, bump)

    def plot(plt):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        off, bump = runs[0.001]
        ax.plot(off["time_s"], off["engine_speed_rpm"], label="key off: engine turned by the wheels")
        ax.plot(off["time_s"], _kinematic_rpm(car, off), "--", label="wheel speed x i_2 x i_fd (reference)")
        ax.plot(bump["time_s"], bump["engine_speed_rpm"], label="bump start (key on)")
        ax.axhline(start, color="k", lw=0.8, ls=":", label=f"start speed {start:.0f} rpm")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("engine speed [rpm]")
        ax.legend(fontsize=7)
        return fig

    return CheckResult(
        "engine_restarts",
        "Engine restarts: turned by the wheels, bump start",
        "gear kinematics n_e = n_wheel i_2 i_fd once the clutch locks; start speed max(n_stall, n_idle / 2) "
        "from the vehicle file",
        [
            "0.2 %: the tyre's drive slip between the wheel and the road does not enter (wheel speed is used);",
            "what is left is the clutch's lock tolerance and the driveline's compliance in the tyre.",
            "The start speed is a threshold: the engine may fire only at or above it, never below.",
        ],
        metrics,
        plot,
        locked_note,
    )
