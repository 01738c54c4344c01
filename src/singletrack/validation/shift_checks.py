"""Validation of the automatic's shifts on the wheel model (docs/model.md "Automatic gearbox").

The reference is the clutch and shift torque balance, restated from the parameter file with
:mod:`.theory` (no model code): while the on-coming clutch slips in the inertia phase it
passes the driver's torque T_max(omega_e) through the new gear, so a_x = (eta T_max i_g i_fd
/ r - R(V)) / (m + J_w / r^2) (the engine's inertia is off the car: it slips); with the clutch
locked, J_e (i_g i_fd / r)^2 joins the mass. The shift map by hand gives the kickdown's gear.
"""

from __future__ import annotations

import math

import numpy as np

from ..results import Result
from . import theory
from .core import CheckResult, Context, Metric, clutch_context, grid_and_legend

STEPS = (0.001, 0.01)
LOCKED = 2
FULL_D = {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": 1.0}
#: pedal 0.2 -> 1 over 400 ms, from 0.5 s: the slowest ramp the issue tried
RAMP = [[0.0, 0.2], [0.5, 0.2], [0.9, 1.0]]


#: Full throttle from 10 m/s in 1st for this long: the 1-2 and 2-3 upshifts and their locks.
UPSHIFT_RUN_S = 12.0


def _balance(car: theory.Car, w_e: np.ndarray, v: np.ndarray, gear: int, locked: bool) -> np.ndarray:
    """a_x [m/s^2] of the torque balance at full load in ``gear`` (module docstring)."""
    ig = car.ratios[gear - 1] * car.i_fd
    force = np.array([car.eta * car.full_load(w) * ig / car.r - car.resistance(x) for w, x in zip(w_e, v, strict=True)])
    return force / car.m_app(gear if locked else None)


def early_lock(car: theory.Car, slip0: float, rise: float, w_lock: float, dt: float) -> float:
    """How long before the end of the inertia phase [s] its clutch may lock. The engine is
    planned to lose the slip s in the time left tau (docs/model.md "Automatic gearbox"),
    s' = -s / tau, while the new gear's input speed rises at ``rise`` = c [rad/s^2], so
    s(tau) = tau (s0 / T - c ln(T / tau)) (T the inertia phase); the clutch locks once
    J_e s <= dt T_cap, what its capacity (the driver's T_max at ``w_lock``) closes in a step."""
    big_t = car.inertia_phase
    c = max(rise, 0.0)
    limit = dt * car.full_load(w_lock) / car.j_e

    def slip(tau: float) -> float:
        return tau * (slip0 / big_t - c * math.log(big_t / tau))

    lo = big_t * math.exp(-slip0 / (c * big_t)) if c > 0.0 else 0.0  # where s reaches 0
    hi = big_t
    if slip(hi) <= limit:
        return big_t
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= 0.0 or slip(mid) <= limit:
            lo = mid
        else:
            hi = mid
    return lo


def _upshift(res, dt: float, old: int, torque_phase: float):
    """(first row in the new gear, first row of the inertia phase, the row the clutch locks),
    or None when the run holds no such upshift (with its clutch locked after it)."""
    gear = res["gear"]
    rows = np.flatnonzero((gear[:-1] == old) & (gear[1:] == old + 1))
    if len(rows) == 0:
        return None
    k = int(rows[0]) + 1
    k_i = k + int(round(torque_phase / dt))
    locked = np.flatnonzero(res["clutch_state"][k_i:] == LOCKED)
    if len(locked) == 0:
        return None
    return k, k_i, k_i + int(locked[0])


def _skipped(reason: str) -> CheckResult:
    return CheckResult("shifts", "Automatic shifts: clutch and shift torque balance", "-", [], [], None, [reason])


def check_shifts(ctx: Context) -> CheckResult:
    ctx, locked_note = clutch_context(ctx)
    car = theory.Car.from_vehicle(ctx.vehicle, ctx.variant)
    if ctx.variant != "default" or car.pac is None:
        return _skipped("the clutch-to-clutch shifts are the wheel model's (default variant, wheel spin states)")
    metrics = []
    traces: dict[float, Result] = {}
    kicks: dict[float, Result] = {}
    torque_phases = []  # (first row, first row of the inertia phase, old gear) of the 1 ms run
    for dt in STEPS:
        res = ctx.run(f"upshifts_{dt}", UPSHIFT_RUN_S, FULL_D, {"vx_mps": 10.0, "gear": 1}, dt=dt)
        traces[dt] = res
        ax, w_e, v = res["ax_mps2"], res["engine_speed_rpm"] * theory.RPM, res["vx_mps"]
        for old in (1, 2):
            found = _upshift(res, dt, old, car.torque_phase)
            if found is None:
                what = f"{old}-{old + 1} at {dt * 1e3:g} ms: upshift (and lock) within {UPSHIFT_RUN_S:g} s"
                metrics.append(Metric(what, 1.0, 0.0, 0.0))
                continue
            k, k_i, lock = found
            if dt == STEPS[0]:
                torque_phases.append((k, k_i, old))
            mid = slice(k_i + int(round(0.05 / dt)), lock - int(round(0.05 / dt)))
            slipping = _balance(car, w_e[mid], v[mid], old + 1, locked=False)
            a_old = float(_balance(car, w_e[k - 1 : k], v[k - 1 : k], old, locked=True)[0])
            a_new = float(_balance(car, w_e[lock : lock + 1], v[lock : lock + 1], old + 1, locked=True)[0])
            end = lock + int(round(0.5 / dt))
            shift = f"{old}-{old + 1} at {dt * 1e3:g} ms"
            i_new = car.ratios[old] * car.i_fd
            slip0 = float(w_e[k_i] - v[k_i] / car.r * i_new)
            # the new gear's input speed: the driven wheels', which speed up with the car and their slip
            w_in = res["wheel_speed_rear_rpm" if car.driven_rear else "wheel_speed_front_rpm"] * theory.RPM * i_new
            half = (k_i + lock) // 2
            rise = float((w_in[lock] - w_in[half]) / ((lock - half) * dt)) if lock > half else 0.0
            early = early_lock(car, slip0, rise, float(w_in[lock]), dt)
            metrics += [
                Metric(
                    f"{shift}: inertia phase a_x, largest deviation from the slipping clutch's balance",
                    0.0,
                    float(np.max(np.abs(ax[mid] - slipping))),
                    0.1,
                    "m/s²",
                    "max",
                ),
                Metric(
                    f"{shift}: inertia phase duration",
                    car.inertia_phase,
                    (lock - k_i) * dt,
                    max(2.001 * dt, early + 1.001 * dt),
                    "s",
                ),
                Metric(
                    f"{shift}: largest a_x from the inertia phase on, over the new gear's locked balance",
                    0.0,
                    float(ax[k_i:end].max() - a_new),
                    0.5,
                    "m/s²",
                    "max",
                ),
                Metric(
                    f"{shift}: smallest a_x in the shift, share of the old gear's locked balance",
                    0.4,
                    float(ax[k:end].min() / a_old),
                    0.0,
                    "",
                    "min",
                ),
            ]
        kick = ctx.run(
            f"kickdown_{dt}",
            2.0,
            {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": RAMP},
            {"vx_mps": 20.0, "gear": 6},
            dt=dt,
        )
        kicks[dt] = kick
        metrics.append(
            Metric(
                f"kickdown, pedal ramped 0.2 → 1 over 400 ms at {dt * 1e3:g} ms: gear changes",
                1.0,
                float(np.count_nonzero(np.diff(kick["gear"]))),
                0.0,
            )
        )

    def plot(plt):
        fig, axs = plt.subplots(1, 2, figsize=(12, 4.5))
        for dt, style in zip(STEPS, ("-", ":"), strict=True):
            res = traces[dt]
            axs[0].plot(res["time_s"], res["ax_mps2"], style, label=f"model a_x, {dt * 1e3:g} ms")
            kick = kicks[dt]
            axs[1].plot(kick["time_s"], kick["gear"], style, label=f"gear, {dt * 1e3:g} ms")
        res = traces[STEPS[0]]
        w_e, v = res["engine_speed_rpm"] * theory.RPM, res["vx_mps"]
        gear = res["gear"].astype(int)
        locked = res["clutch_state"] == LOCKED
        balance = np.array(
            [
                float(_balance(car, w_e[j : j + 1], v[j : j + 1], max(g, 1), bool(lk))[0])
                for j, (g, lk) in enumerate(zip(gear, locked, strict=True))
            ]
        )
        for k, k_i, old in torque_phases:  # the old gear's balance, the on-coming clutch's share taken off
            rows = slice(k, k_i)
            s = (np.arange(k, k_i) - k) / (k_i - k)
            share = 1.0 - s * (1.0 - car.ratios[old] / car.ratios[old - 1])
            ig = car.ratios[old - 1] * car.i_fd
            force = [
                f * car.eta * car.full_load(w) * ig / car.r - car.resistance(x)
                for f, w, x in zip(share, w_e[rows], v[rows], strict=True)
            ]
            balance[rows] = np.array(force) / car.m_app(old)
        label = "torque balance (locked, torque phase, slipping), 1 ms rows"
        axs[0].plot(res["time_s"], balance, "k--", lw=0.8, label=label)
        axs[0].set(xlabel="time [s]", ylabel="a_x [m/s²]", title="full throttle in D from 10 m/s: 1-2 and 2-3")
        axs[1].set(xlabel="time [s]", ylabel="gear", title="kickdown, pedal 0.2 → 1 over 400 ms, 6th at 20 m/s")
        grid_and_legend(axs, fontsize=7)
        return fig

    return CheckResult(
        "shifts",
        "Automatic shifts: clutch and shift torque balance",
        "torque balance from the parameter file: in the inertia phase the slipping on-coming clutch passes "
        "T_max(ω_e), a_x = (η T_max i_g i_fd / r − R(V)) / (m + J_w/r²); locked, J_e (i_g i_fd / r)² joins "
        "the mass; the kickdown's gear count from the shift map by hand (one pedal movement, one shift)",
        [
            "inertia-phase a_x ±0.1 m/s²: the rear tyre's force follows the clutch torque with its relaxation "
            "length (σ/u ≈ 25 ms), and the balance leaves out the tyre's slip changing;",
            "inertia phase ±2 steps, or one step more than the clutch may lock early: it starts at a step "
            "boundary and the clutch locks once the slip is within what its capacity closes in one step, "
            "J_e s ≤ dt T_max, the slip s(τ) = τ (s0/T − c ln(T/τ)) of the engine planned to lose it in the "
            "time τ left while the new gear's input speed (the driven wheels', measured over the phase's second "
            "half) rises at c (at 10 ms about 1.5 steps of the E90's slip fall; a stronger engine locks earlier);",
            "surge ≤ 0.5 m/s² and dip ≥ 40 % of the old gear's drive: what a driver feels as a smooth "
            "full-throttle upshift (issue #19), the slipping clutch's level lying above the locked one by the "
            "engine's inertia share of the mass;",
            "kickdown: exactly one gear change, an integer.",
        ],
        metrics,
        plot,
        [f"torque phase {car.torque_phase:g} s, inertia phase {car.inertia_phase:g} s (the vehicle file)"]
        + locked_note,
    )
