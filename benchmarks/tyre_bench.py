"""PAC2002 tyre micro-benchmark: nanoseconds per compiled call, one axle's mirrored pair.

    python benchmarks/tyre_bench.py            # about 10 s
    python benchmarks/tyre_bench.py --n 200000

Each call is timed inside a compiled loop over random slips and loads (so call overhead
from Python is not counted) with the reference tyre of the default E90; the best of
several repeats is printed. Figures, not tests. At alpha = 0 (straight running) the pair's
two tyres see the same slips and are evaluated once.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from singletrack._jit import JIT_ENABLED, jit
from singletrack.params import load_vehicle
from singletrack.physics import pac2002 as pk
from singletrack.tyre_data import tyre_arrays


@jit
def _loop_forces(kappa, alpha, fz, c):
    s = 0.0
    for i in range(kappa.size):
        fx, fy, mz = pk.axle_forces(kappa[i], alpha[i], fz[i], 1.0, c, 0)
        s += fx + fy + mz
    return s


@jit
def _loop_straight(kappa, alpha, fz, c):
    s = 0.0
    for i in range(kappa.size):
        fx, fy, mz = pk.axle_forces(kappa[i], 0.0, fz[i], 1.0, c, 0)
        s += fx + fy + mz
    return s


@jit
def _loop_xy(kappa, alpha, fz, c):
    s = 0.0
    for i in range(kappa.size):
        fx, fy = pk.axle_forces_xy(kappa[i], alpha[i], fz[i], 1.0, c, 0)
        s += fx + fy
    return s


@jit
def _loop_fx0(kappa, alpha, fz, c):
    s = 0.0
    for i in range(kappa.size):
        s += pk.axle_fx0(kappa[i], fz[i], 1.0, c, 0)
    return s


@jit
def _loop_fy0(kappa, alpha, fz, c):
    s = 0.0
    for i in range(kappa.size):
        s += pk.axle_fy0(alpha[i], fz[i], 1.0, c, 0)
    return s


@jit
def _loop_aux(kappa, alpha, fz, c):
    s = 0.0
    for i in range(kappa.size):
        sk, sa = pk.relaxation_lengths(fz[i], c, 0)
        s += sk + sa + pk.axle_peak_mu(fz[i], 1.0, c, 0)
    return s


@jit
def _loop_empty(kappa, alpha, fz, c):
    s = 0.0
    for i in range(kappa.size):
        s += kappa[i] + alpha[i] + fz[i] + c[i % 8]
    return s


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="calls per repeat")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    front, _ = tyre_arrays(load_vehicle())
    rng = np.random.default_rng(1)
    kappa = rng.uniform(-0.3, 0.3, args.n)
    alpha = rng.uniform(-0.3, 0.3, args.n)
    fz = rng.uniform(3000.0, 10000.0, args.n)
    print(f"PAC2002 axle (mirrored pair), {'compiled' if JIT_ENABLED else 'plain Python'}, {args.n} calls per repeat")
    for label, f in (
        ("loop overhead", _loop_empty),
        ("axle_forces (combined, with M_z)", _loop_forces),
        ("axle_forces at alpha = 0 (straight)", _loop_straight),
        ("axle_forces_xy (combined, no M_z)", _loop_xy),
        ("axle_fx0 (pure)", _loop_fx0),
        ("axle_fy0 (pure)", _loop_fy0),
        ("relaxation_lengths + axle_peak_mu", _loop_aux),
    ):
        f(kappa, alpha, fz, front)
        best = min(_timed(f, kappa, alpha, fz, front) for _ in range(args.repeats))
        print(f"  {label:36s} {best / args.n * 1e9:8.1f} ns per call")


def _timed(f, *a) -> float:
    t0 = time.perf_counter()
    f(*a)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
