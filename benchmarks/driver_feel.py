"""Re-measure the eight driver-noticeable drives of issue #19 on the default BMW E90.

    python benchmarks/driver_feel.py            # dt = 1 ms and 10 ms, a few minutes on 2 cores
    python benchmarks/driver_feel.py --quick    # dt = 10 ms only

Each drive is a scenario file run with :func:`singletrack.simulate` (the public API only; the
PAC2002 curve of drive 8 is the validation's numpy restatement of the tyre file). Figures, not
tests: the Markdown table (drive, quantity, 1 ms, 10 ms) is printed for the issue and the
changelog. Definitions of each figure are in the drive's docstring.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import singletrack

VEHICLE = "bmw_e90_320i"
G = 9.80665
RPM = math.pi / 30.0
KMH = 1.0 / 3.6
Row = tuple[str, str, str]

_tmp = Path(tempfile.mkdtemp(prefix="driver_feel_"))
_veh = singletrack.load_vehicle(VEHICLE)
R_W = float(_veh.values["wheels.dynamic_radius_m"])
STEER_RATIO = float(_veh.values["steering.steering_ratio"])


def _toml(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def run(name: str, duration: float, inputs: dict, initial: dict | None, dt: float, aids: dict | None = None):
    """Write the drive as a scenario file and run it at ``dt`` (the duration rounded up to 10 ms)."""
    duration = round(math.ceil(duration / 0.01 - 1e-9) * 0.01, 6)
    lines = [f'name = "{name}"', f"duration_s = {duration!r}", f'vehicle = "{VEHICLE}"']
    if initial:
        lines.append("[initial]")
        lines += [f"{k} = {_toml(v)}" for k, v in initial.items()]
    lines.append("[inputs]")
    lines += [f"{k} = {_toml(v)}" for k, v in inputs.items()]
    path = _tmp / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return singletrack.simulate(str(path), dt=dt, driver_aids=aids)


def at(res, column: str, t: float) -> float:
    """The column's value in the row nearest time ``t``."""
    k = int(np.argmin(np.abs(res["time_s"] - t)))
    return float(res[column][k])


def f(x: float, digits: int = 2) -> str:
    if isinstance(x, float) and not math.isfinite(x):
        return "–"
    return f"{x:.{digits}f}"


def step(t0: float, v0: float, v1: float) -> list[list[float]]:
    return [[0.0, v0], [t0, v0], [t0, v1]]


# -- 1 -----------------------------------------------------------------------------------------


def drive_upshift(dt: float) -> list[Row]:
    """Full throttle in D from 10 m/s in 1st. For each shift (first row in the new gear, t_s):
    a_x 50 ms before t_s, the lowest a_x over [t_s - 50 ms, t_s + 0.6 s] and the highest after it
    in that window, and the new
    gear's level, a_x at t_s + 0.8 s."""
    res = run(
        "upshift",
        7.0,
        {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": 1.0},
        {"vx_mps": 10.0, "gear": 1},
        dt,
    )
    t, g, ax = res["time_s"], res["gear"], res["ax_mps2"]
    rows: list[Row] = []
    for a, b in ((1, 2), (2, 3)):
        idx = np.nonzero((g[:-1] == a) & (g[1:] == b))[0]
        label = f"1 upshift {a}-{b}"
        if idx.size == 0:
            rows.append((label, "a_x before → lowest → highest → new gear [m/s²]", "no shift"))
            continue
        ts = float(t[idx[0] + 1])
        w = np.nonzero((t >= ts - 0.05) & (t <= ts + 0.6))[0]
        lo = w[0] + int(np.argmin(ax[w]))
        hi = lo + int(np.argmax(ax[lo : w[-1] + 1]))
        text = " → ".join(
            f(float(v)) for v in (at(res, "ax_mps2", ts - 0.05), ax[lo], ax[hi], at(res, "ax_mps2", ts + 0.8))
        )
        rows.append((label, "a_x before → lowest → highest → new gear [m/s²]", text))
        rows.append((label, "shift at [s]", f(ts, 3)))
    return rows


# -- 2 -----------------------------------------------------------------------------------------


def drive_kickdown(dt: float) -> list[Row]:
    """D in 6th at 20 m/s, pedal 0.2 held 2 s, then ramped to 1 over the ramp time: the gears
    engaged from the ramp's start (repeats and neutral rows dropped), the time from the ramp's
    start to a_x > 1 m/s²."""
    rows: list[Row] = []
    t0 = 2.0
    for ramp in (0.05, 0.1, 0.2, 0.4):
        res = run(
            "kickdown",
            t0 + ramp + 3.0,
            {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": [[0.0, 0.2], [t0, 0.2], [t0 + ramp, 1.0]]},
            {"vx_mps": 20.0, "gear": 6},
            dt,
        )
        t, g, ax = res["time_s"], res["gear"], res["ax_mps2"]
        seq: list[int] = []
        for x in g[t >= t0 - dt / 2]:
            if x != 0 and (not seq or seq[-1] != int(x)):
                seq.append(int(x))
        drive = (t >= t0) & (ax > 1.0)
        t_drive = float(t[int(np.argmax(drive))] - t0) if drive.any() else math.inf
        label = f"2 kickdown, ramp {ramp * 1e3:g} ms"
        rows.append((label, "gears", "→".join(map(str, seq))))
        rows.append((label, "time to a_x > 1 m/s² [s]", f(t_drive, 3)))
    return rows


# -- 3 -----------------------------------------------------------------------------------------


def drive_brake(dt: float) -> list[Row]:
    """Full brake pedal from 100 km/h in neutral on the dry road, ABS on and off: distance to
    u < 0.05 m/s, the lowest wheel speed over road speed omega r / u of each axle while
    u > 2 m/s (0 = locked), and the share of the stop with abs_active = 1."""
    rows: list[Row] = []
    for on in (True, False):
        res = run(
            "brake",
            6.0,
            {"brake_pedal": 1.0, "manual_gear_stick": 0, "clutch_pedal": 1.0},
            {"vx_mps": 100.0 * KMH, "gear": 0},
            dt,
            {"abs": on},
        )
        u = res["vx_mps"]
        stop = int(np.argmax(u < 0.05)) if (u < 0.05).any() else len(u) - 1
        moving = u > 2.0
        label = f"3 full brake 100 km/h, ABS {'on' if on else 'off'}"
        rows.append((label, "stopping distance [m]", f(float(res["distance_m"][stop]))))
        for axle in ("front", "rear"):
            ratio = res[f"wheel_speed_{axle}_rpm"][moving] * RPM * R_W / u[moving]
            rows.append((label, f"lowest ω r / u {axle} (0 = locked)", f(float(ratio.min()), 3)))
        rows.append((label, "share of the stop with abs_active", f(float(res["abs_active"][:stop].mean()), 3)))
    return rows


# -- 4 -----------------------------------------------------------------------------------------

SWD_HZ = 0.7
SWD_DWELL = 0.5
SWD_T0 = 0.5


def swd_steer(amp_deg: float) -> list[list[float]]:
    """The sine with dwell at the road wheel: 0.7 Hz sine, held 500 ms at its second peak."""
    w = 2.0 * math.pi * SWD_HZ
    t34 = 0.75 / SWD_HZ
    pts = [[0.0, 0.0]]
    for k in range(0, 215):
        s = k * 0.005
        if s > t34:
            break
        pts.append([SWD_T0 + s, amp_deg * math.sin(w * s)])
    pts.append([SWD_T0 + t34, -amp_deg])
    pts.append([SWD_T0 + t34 + SWD_DWELL, -amp_deg])
    for k in range(1, 73):
        s = t34 + k * 0.005
        if s >= 1.0 / SWD_HZ:
            break
        pts.append([SWD_T0 + SWD_DWELL + s, amp_deg * math.sin(w * s)])
    pts.append([SWD_T0 + SWD_DWELL + 1.0 / SWD_HZ, 0.0])
    return pts


def drive_steer(dt: float) -> list[Row]:
    """Coasting at 80 km/h in neutral, road wheel stepped 0 → 6° at 0.5 s: body slip angle beta
    3 s after the step and its largest magnitude (a spin: |beta| > 20°). FMVSS 126: A is the
    road-wheel angle at which a_y first reaches 0.3 g in a 13.5 °/s steering-wheel ramp at
    80 km/h (speed held by the scenario driver); the sine with dwell then coasts from 80 km/h in
    6th (throttle released), left first, amplitudes 1.5 A ... 6.5 A in steps of 0.5 A. Pass: yaw
    rate 1.0 s after the end of steer at most 35 % of the second yaw-rate peak, 1.75 s after at
    most 20 %; reported: the largest amplitude up to which every one passes, and the lateral
    displacement 1.07 s after the start of steer at that amplitude."""
    v80 = 80.0 * KMH
    rows: list[Row] = []
    res = run(
        "step_steer", 3.5, {"steer_deg": step(0.5, 0.0, 6.0), "manual_gear_stick": 0}, {"vx_mps": v80, "gear": 0}, dt
    )
    beta = res["beta_deg"]
    label = "4 step steer 6°, 80 km/h coasting"
    rows.append((label, "β at 3 s after the step [°]", f(at(res, "beta_deg", 3.5), 1)))
    rows.append(
        (
            label,
            "largest \\|β\\| [°]; spins (\\|β\\| > 20°)",
            f"{f(float(np.abs(beta).max()), 1)}; {'yes' if np.abs(beta).max() > 20.0 else 'no'}",
        )
    )
    rate = 13.5 / STEER_RATIO
    ramp = run(
        "swd_ramp",
        6.0,
        {
            "steer_deg": [[0.0, 0.0], [0.5, 0.0], [6.0, rate * 5.5]],
            "target_speed_mps": v80,
            "gear_type_switch": 1,
            "automatic_gear": 6,
        },
        {"vx_mps": v80, "gear": 6},
        dt,
    )
    hit = ramp["ay_mps2"] >= 0.3 * G
    if not hit.any():
        rows.append(("4 sine with dwell", "A (road wheel) [°]", "0.3 g not reached"))
        return rows
    k = int(np.argmax(hit))
    amp_a = float(ramp["steer_deg"][k])
    rows.append(
        ("4 sine with dwell", "A (road wheel) [°] / steering wheel [°]", f"{f(amp_a, 3)} / {f(amp_a * STEER_RATIO, 1)}")
    )
    t_end = SWD_T0 + SWD_DWELL + 1.0 / SWD_HZ
    passed = math.nan
    lateral = math.nan
    worst = ""
    for m in np.arange(1.5, 6.51, 0.5):
        amp = float(m) * amp_a
        res = run(
            "swd", t_end + 2.0, {"steer_deg": swd_steer(amp), "manual_gear_stick": 6}, {"vx_mps": v80, "gear": 6}, dt
        )
        t, r = res["time_s"], res["yaw_rate_dps"]
        after = t >= SWD_T0 + 0.5 / SWD_HZ
        peak = float(r[after].min())
        r1 = at(res, "yaw_rate_dps", t_end + 1.0) / peak
        r175 = at(res, "yaw_rate_dps", t_end + 1.75) / peak
        if r1 <= 0.35 and r175 <= 0.20:
            passed = float(m)
            lateral = at(res, "y_m", SWD_T0 + 1.07) - at(res, "y_m", SWD_T0)
        else:
            beta = f(float(np.abs(res["beta_deg"]).max()), 1)
            worst = f"{m:g} A: {f(r1 * 100, 0)} % / {f(r175 * 100, 0)} %, largest \\|β\\| {beta}°"
            break
    rows.append(
        (
            "4 sine with dwell",
            "largest amplitude passing (all below pass) [A]",
            "none" if math.isnan(passed) else f"{passed:g} A",
        )
    )
    rows.append(("4 sine with dwell", "first failing: yaw ratio at 1 s / 1.75 s, \\|β\\|", worst or "none fails"))
    rows.append(("4 sine with dwell", "lateral displacement 1.07 s, largest passing [m]", f(lateral)))
    return rows


# -- 5 and 8 ----------------------------------------------------------------------------------

CLUTCH_AT = 0.5
LAUNCH = {
    "manual_gear_stick": 1,
    "throttle_pedal": 1.0,
    "clutch_pedal": [[0.0, 1.0], [CLUTCH_AT, 1.0], [CLUTCH_AT + 0.01, 0.0]],
}


def drive_tcs_launch(dt: float) -> list[Row]:
    """Full throttle in 1st from rest, clutch let in over 10 ms at 0.5 s, TCS on: a_x in the row
    the clutch locks, then the lowest a_x after it, then the highest after that; the lowest
    engine speed after the clutch is let in; the time the rear wheels stand while u > 0.5 m/s."""
    res = run("tcs_launch", 2.5, LAUNCH, None, dt, {"tcs": True})
    t, ax = res["time_s"], res["ax_mps2"]
    label = "5 TCS launch"
    locked = (res["clutch_state"] == 2) & (t > CLUTCH_AT)
    rows: list[Row] = []
    if locked.any():
        k = int(np.argmax(locked))
        lo = k + int(np.argmin(ax[k:]))
        hi = lo + int(np.argmax(ax[lo:]))
        rows.append((label, "clutch locks at [s]", f(float(t[k]), 3)))
        rows.append(
            (
                label,
                "a_x at lock → lowest → highest after [m/s²]",
                f"{f(float(ax[k]))} → {f(float(ax[lo]))} → {f(float(ax[hi]))}",
            )
        )
    else:
        rows.append((label, "clutch locks at [s]", "never"))
    rows.append(
        (label, "lowest engine speed after 0.5 s [rpm]", f(float(res["engine_speed_rpm"][t >= CLUTCH_AT].min()), 0))
    )
    stood = (res["wheel_speed_rear_rpm"] == 0.0) & (res["vx_mps"] > 0.5)
    rows.append((label, "time rear wheels stand while rolling [s]", f(float(stood.sum()) * dt, 3)))
    rows.append((label, "share of the run with tcs_active", f(float(res["tcs_active"].mean()), 3)))
    return rows


def _pac_rear():
    """The rear axle's PAC2002 F_x(kappa) as the validation restates it (no F_x shifts)."""
    try:
        from singletrack.validation import pac2002_reference as ref
    except ImportError:  # pragma: no cover - the validation ships with the package
        return None
    tm = _veh.tyre_model
    if tm is None:
        return None
    curve = {**tm.rear, **{k: 0.0 for k in ("PHX1", "PHX2", "PVX1", "PVX2")}}
    mu = float(_veh.values["environment.road_friction"])
    return lambda kappa, fz: ref.axle(curve, kappa, np.zeros(kappa.size), fz, mu)[0]


def drive_clutch_dump(dt: float) -> list[Row]:
    """Full throttle in 1st from rest, clutch let in over 10 ms at 0.5 s, TCS off: on rows with
    u >= 2 m/s and kinematic slip (omega r - u) / u >= 0.1, the rear F_x / F_z against PAC2002 at
    that slip (mean model, mean PAC2002, largest difference), the model's slip_ratio_rear against
    the kinematic slip, and the mean a_x over the first second after the clutch is let in."""
    res = run("clutch_dump", CLUTCH_AT + 1.0, LAUNCH, None, dt, {"tcs": False})
    u, t = res["vx_mps"], res["time_s"]
    slip = (res["wheel_speed_rear_rpm"] * RPM * R_W - u) / np.maximum(u, 1e-9)
    sel = (u >= 2.0) & (slip >= 0.1)
    label = "8 clutch dump, TCS off"
    rows: list[Row] = [
        (
            label,
            "mean a_x over the first second [m/s²]",
            f(float(res["ax_mps2"][(t >= CLUTCH_AT) & (t < CLUTCH_AT + 1.0 - dt / 2)].mean())),
        )
    ]
    if not sel.any():
        rows.append((label, "rows with u ≥ 2 m/s and slip ≥ 0.1", "none"))
        return rows
    fz = res["fz_rear_n"][sel]
    mu_model = res["fx_rear_n"][sel] / fz
    rows.append(
        (label, "kinematic slip on those rows: min … max", f"{f(float(slip[sel].min()))} … {f(float(slip[sel].max()))}")
    )
    rows.append(
        (
            label,
            "\\|slip_ratio_rear − kinematic slip\\|, largest",
            f(float(np.abs(res["slip_ratio_rear"][sel] - slip[sel]).max()), 4),
        )
    )
    rows.append((label, "rear F_x / F_z, mean", f(float(mu_model.mean()), 3)))
    pac = _pac_rear()
    if pac is not None:
        mu_pac = pac(slip[sel], fz) / fz
        rows.append((label, "PAC2002 F_x / F_z at the kinematic slip, mean", f(float(mu_pac.mean()), 3)))
        rows.append((label, "\\|model − PAC2002\\| / F_z, largest", f(float(np.abs(mu_model - mu_pac).max()), 4)))
    return rows


# -- 6 -----------------------------------------------------------------------------------------

ICE_ON, ICE_OFF = 2.0, 2.5


def drive_ice(dt: float) -> list[Row]:
    """Steady corners (speed held, 3rd-gear automatic), both axles on mu = 0.1 from 2.0 to 2.5 s,
    then the vehicle's value: a_y in the last row on the ice, the first row after and its peak
    after the patch (the tyres leave the ice at the slip angles the ice let grow, so a_y rises
    past its steady value), the time to 90 % of that rise and to the peak, a_y 0.5 s after the
    patch, and the largest |beta| after it. Two corners: 15 m/s at 3.2° road wheel (the
    validation's) and 20 m/s at 5°."""
    patch = [[0.0, 0.0], [ICE_ON, 0.0], [ICE_ON, 0.1], [ICE_OFF, 0.1], [ICE_OFF, 0.0]]
    rows: list[Row] = []
    for speed, steer in ((15.0, 3.2), (20.0, 5.0)):
        res = run(
            "ice",
            ICE_OFF + 1.0,
            {
                "steer_deg": steer,
                "target_speed_mps": speed,
                "gear_type_switch": 1,
                "automatic_gear": 6,
                "road_friction_front": patch,
                "road_friction_rear": patch,
            },
            {"vx_mps": speed, "gear": 3},
            dt,
        )
        t, ay = res["time_s"], res["ay_mps2"]
        k = int(np.searchsorted(t, ICE_OFF - 0.5 * dt))
        lo = float(ay[k - 1])
        peak = k + int(np.argmax(ay[k:]))
        hi = float(ay[peak])
        share = (ay[k:] - lo) / (hi - lo)
        t90 = float(t[k + int(np.argmax(share >= 0.9))] - t[k] + dt) if (share >= 0.9).any() else math.inf
        label = f"6 ice patch 0.5 s, {speed:g} m/s at {steer:g}°"
        rows += [
            (label, "a_y before the patch [m/s²]", f(at(res, "ay_mps2", ICE_ON - 0.1))),
            (
                label,
                "a_y last row on ice → first row after → peak [m/s²]",
                f"{f(lo)} → {f(float(ay[k]))} → {f(hi)}",
            ),
            (label, "time to 90 % of the rise; to the peak [s]", f"{f(t90, 3)}; {f(float(t[peak] - t[k] + dt), 3)}"),
            (label, "a_y 0.5 s after the patch [m/s²]", f(at(res, "ay_mps2", ICE_OFF + 0.5))),
            (label, "largest \\|β\\| after the patch [°]", f(float(np.abs(res["beta_deg"][k:]).max()), 1)),
        ]
    return rows


# -- 7 -----------------------------------------------------------------------------------------


def drive_restarts(dt: float) -> list[Row]:
    """Manual gearbox. (a) 5 m/s in 2nd, key off, clutch let in at 0.2 s: engine speed 0.5 s
    later. (b) bump start: 5 m/s in 2nd, key off, clutch let in at 0.05 s, key on at 0.1 s: does
    it fire, and when. (c) 15 m/s in 3rd, clutch let in at 0.1 s, key off at 0.5 s, on at
    1.0 s: does it run again, and how long after the key."""
    rows: list[Row] = []
    a = run(
        "restart_off",
        1.5,
        {"contact_key": 0, "manual_gear_stick": 2, "clutch_pedal": step(0.2, 1.0, 0.0)},
        {"vx_mps": 5.0, "gear": 2},
        dt,
    )
    rows.append(
        ("7a clutch in, key off, 5 m/s 2nd", "engine speed 0.5 s after [rpm]", f(at(a, "engine_speed_rpm", 0.7), 0))
    )
    gear2 = float(_veh.forward_ratios[1]) * float(_veh.values["final_drive.ratio"])
    rows.append(
        (
            "7a clutch in, key off, 5 m/s 2nd",
            "wheels through the gears then [rpm]",
            f(at(a, "wheel_speed_rear_rpm", 0.7) * gear2, 0),
        )
    )
    b = run(
        "bump",
        2.0,
        {"contact_key": [[0.0, 0], [0.1, 1]], "manual_gear_stick": 2, "clutch_pedal": step(0.05, 1.0, 0.0)},
        {"vx_mps": 5.0, "gear": 2},
        dt,
    )
    fired = b["engine_running"] > 0.5
    rows.append(
        (
            "7b bump start 5 m/s 2nd",
            "fires; at [s]; runs at the end",
            f"{'yes' if fired.any() else 'no'}; "
            f"{f(float(b['time_s'][int(np.argmax(fired))]), 3) if fired.any() else '–'}; "
            f"{'yes' if fired[-1] else 'no'}",
        )
    )
    c = run(
        "key_cycle",
        1.5,
        {"contact_key": [[0.0, 1], [0.5, 0], [1.0, 1]], "manual_gear_stick": 3, "clutch_pedal": step(0.1, 1.0, 0.0)},
        {"vx_mps": 15.0, "gear": 3},
        dt,
    )
    t = c["time_s"]
    on = (t >= 1.0 - dt / 2) & (c["engine_running"] > 0.5)
    off = (t > 0.6) & (t < 1.0 - dt / 2)
    rows.append(
        (
            "7c key off/on rolling 15 m/s 3rd",
            "stops with the key off",
            "yes" if c["engine_running"][off].max() == 0.0 else "no",
        )
    )
    rows.append(
        (
            "7c key off/on rolling 15 m/s 3rd",
            "runs again; after the key [s]",
            f"yes; {f(float(t[int(np.argmax(on))]) - 1.0, 3)}" if on.any() else "no",
        )
    )
    return rows


DRIVES: list[Callable[[float], list[Row]]] = [
    drive_upshift,
    drive_kickdown,
    drive_brake,
    drive_steer,
    drive_tcs_launch,
    drive_ice,
    drive_restarts,
    drive_clutch_dump,
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="dt = 10 ms only")
    args = ap.parse_args()
    steps = (0.01,) if args.quick else (0.001, 0.01)
    table: dict[tuple[str, str], dict[float, str]] = {}
    t0 = time.perf_counter()
    for drive in DRIVES:
        for dt in steps:
            for label, quantity, value in drive(dt):
                table.setdefault((label, quantity), {})[dt] = value
    print("| drive | quantity | 1 ms | 10 ms |")
    print("|---|---|---|---|")
    for (label, quantity), values in table.items():
        print(f"| {label} | {quantity} | {values.get(0.001, '–')} | {values.get(0.01, '–')} |")
    print(f"\n{VEHICLE}, singletrack {singletrack.__version__}, {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
