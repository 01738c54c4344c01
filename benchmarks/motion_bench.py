"""Cost of one motion-cue step on this machine (prints, asserts nothing).

    python benchmarks/motion_bench.py [--repeat 3]

The cue of test3 (100 001 rows) is computed the way the server does it: one call
of ``Cue.step`` per output row (the compiled ``cue_step`` behind one Python call).
Printed: the cost per step over the whole drive; the stroke limiter alone for a
pose inside the soft limit and for one beyond it (its bisection runs the inverse
kinematics about 50 times), each one Python call; and the model's own step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import singletrack
from singletrack.motion.cue import CUE_COLUMNS, Cue
from singletrack.motion.platform import limit_pose, load_platform


def per_step(cue: Cue, rows: np.ndarray) -> float:
    cue.reset()
    step = cue.step
    t0 = time.perf_counter()
    for k in range(rows.shape[0]):
        step(rows[k])
    return (time.perf_counter() - t0) / rows.shape[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rows = np.ascontiguousarray(singletrack.simulate("test3").data)
    cue = Cue(0.001)
    table = cue.run(rows[:100])  # compile
    table = cue.run(rows)
    limited = table[:, CUE_COLUMNS.index("limiter_scale")] < 1.0
    best = min(per_step(cue, rows) for _ in range(args.repeat))
    g = load_platform().geometry()
    R, legs = np.empty((3, 3)), np.empty(6)
    limiter = {}
    for label, rest in (("inside", [0.02, 0, 0, 0, 0, 0.0]), ("beyond", [0.4, 0.2, 0, 0, 0, 0.2])):
        rest, tilt = np.array(rest), np.zeros(6)
        limit_pose(g, tilt, rest, R, legs)
        t0 = time.perf_counter()
        for _ in range(20000):
            limit_pose(g, tilt, rest, R, legs)
        limiter[label] = (time.perf_counter() - t0) / 20000
    sim = singletrack.Simulator()
    u = {"contact_key": 1}
    sim.step(u)
    t0 = time.perf_counter()
    n = 20000
    for _ in range(n):
        sim.step(u)
    model = (time.perf_counter() - t0) / n
    print(f"motion cue, test3 ({rows.shape[0]} rows), one Cue.step per row (best of {args.repeat}):")
    print(f"  all steps:                       {best * 1e6:7.2f} us per step")
    print(f"  limiter active in                {limited.mean():7.1%} of the steps")
    print(f"  limiter alone, pose inside:      {limiter['inside'] * 1e6:7.2f} us per call")
    print(f"  limiter alone, pose beyond:      {limiter['beyond'] * 1e6:7.2f} us per call")
    print(f"  model step (Simulator.step):     {model * 1e6:7.2f} us per step, for comparison")
    print(f"  cue share of a 1 kHz tick:       {best * 1e3 * 100:7.2f} %")


if __name__ == "__main__":
    main()
