"""The classical washout against the optimal cueing (``--cueing mpc``) on the reference
drives (prints, asserts nothing).

    python benchmarks/cueing.py [--drives test1,iso3888_80]

The drives are the motion checks' (every built-in scenario, an ISO 3888-1 lane change
at 80 km/h, a full-throttle launch, a full-brake stop from 100 km/h) on the default
car and the built-in platform, 1 ms rows. Printed, as a Markdown table for
docs/motion.md: the RMS perceived error per excited axis of both cueings, the
largest share of a leg's stroke each uses, the largest tilt rate, the legs' largest
acceleration and the mpc's fallback rows; then the time of one mpc solve (the controller update at 100 Hz,
p50 and p99 over every solve of every drive) and of one whole mpc cue row.
"""

from __future__ import annotations

import argparse
import platform as host
import time

import numpy as np

from singletrack.motion.cue import CUE_COLUMNS, Cue, head_position
from singletrack.motion.mpc import MpcCue
from singletrack.motion.perception import EXCITED_AXES, perception_figures
from singletrack.params import load_vehicle
from singletrack.validation.core import Context
from singletrack.validation.motion_checks import motion_drives

L0 = CUE_COLUMNS.index("leg1_m")


def share(cue, table: np.ndarray) -> float:
    pf = cue.platform
    n = pf.neutral_legs()
    d = table[:, L0 : L0 + 6] - n
    return float(np.max(np.where(d >= 0.0, d / (pf.leg_max_m - n), -d / (n - pf.leg_min_m))))


def leg_acc(table: np.ndarray, dt: float) -> float:
    return float((np.abs(np.diff(table[:, L0 : L0 + 6], 2, axis=0)) / dt**2).max())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--drives", help="comma-separated subset of the drives")
    args = ap.parse_args()
    car = load_vehicle(None)
    ctx = Context(car)
    drives = motion_drives(ctx)
    if args.drives:
        drives = {k: v for k, v in drives.items() if k in args.drives.split(",")}
    head, g = head_position(car), float(car.get("environment.gravity_mps2"))
    solves: list[float] = []
    rows_total, mpc_time = 0, 0.0
    print("| drive | " + " | ".join(f"{a}: classical / mpc" for a in EXCITED_AXES) + " | stroke used | tilt rate max "
          "[deg/s] | leg acceleration max [m/s²] | fallbacks |")  # fmt: skip
    print("|---|" + "---|" * (len(EXCITED_AXES) + 4))
    for name, res in drives.items():
        rows = np.ascontiguousarray(res.data)
        classical = Cue(ctx.dt, None, head, g)
        tc = classical.run(rows)
        mpc = MpcCue(ctx.dt, None, head, g, timing=True)
        mpc.run(rows[:50])
        mpc.solve_times.clear()
        t0 = time.perf_counter()
        tm = mpc.run(rows)
        mpc_time += time.perf_counter() - t0
        rows_total += rows.shape[0]
        solves += mpc.solve_times
        fc = perception_figures(tc, CUE_COLUMNS, classical.washout.tilt_rate_limit_dps, classical.settings.perception)
        fm = perception_figures(tm, CUE_COLUMNS, mpc.washout.tilt_rate_limit_dps, mpc.settings.perception)
        cells = []
        for a in EXCITED_AXES:
            c, m = fc["axes"][a], fm["axes"][a]
            cells.append(f"{c['rms_error']:.3f} / **{m['rms_error']:.3f}**" if c["excited"] else "(not excited)")
        print(
            f"| {name} | " + " | ".join(cells) + f" | {share(classical, tc):.3f} / {share(mpc, tm):.3f} | "
            f"{fc['tilt_rate_max_dps']:.3f} / {fm['tilt_rate_max_dps']:.3f} | "
            f"{leg_acc(tc, ctx.dt):.2f} / {leg_acc(tm, ctx.dt):.2f} | {mpc.fallbacks} |"
        )
    t = np.array(solves) * 1e6
    print()
    print(f"machine: {host.machine()}, {host.python_implementation()} {host.python_version()}")
    p50, p99 = np.percentile(t, 50), np.percentile(t, 99)
    print(f"mpc solve (100 Hz update): p50 {p50:.1f} us, p99 {p99:.1f} us, max {t.max():.1f} us, {t.size} solves")
    print(f"mpc cue row (1 ms rows, the classical cue alongside): {mpc_time / rows_total * 1e6:.1f} us per row")


if __name__ == "__main__":
    main()
