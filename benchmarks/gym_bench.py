"""Gymnasium environments: env-steps/s and vehicle-steps/s against the bare kernel.

    python benchmarks/gym_bench.py              # under a minute
    python benchmarks/gym_bench.py --markdown   # also the table as Markdown (docs/gym.md)
    python benchmarks/gym_bench.py --json FILE  # and the raw figures
    python benchmarks/gym_bench.py --variant thesis  # the report's model instead of the default car

For N = 1, 64 and 1024 cars of ``singletrack/PathFollow-v0`` (cockpit mode, 20 ms control
period = 20 physics steps of 1 ms, on a 2 km straight with the circuit's 4 m point spacing so
that held actions keep every car driving) it times three things:

- ``raw``: the physics alone, ``vehicle_step`` 20 times per car in a ``prange`` loop (a plain
  loop below the env's own parallel threshold), inputs held, nothing else;
- ``kernel``: the environment's compiled step (the same physics plus the outputs row of the
  observation, the projection on the track, the preview, reward and termination);
- ``env``: the whole ``VectorEnv.step`` as a learner calls it (action checks, copies, info).

The three take turns in short blocks and the best block of each counts, so a machine shared
with other work disturbs the comparison less (the load average is printed with the figures).

Overhead = time / raw time - 1. A last line does the same for 1024 cars on one thread (plain
loops, no thread scheduling in the figure): the compiled cost the environment adds per car.
Targets (printed, not asserted): at least 1e7 vehicle-steps/s at N = 1024 on 2 cores, and an
overhead of at most 20 %. It also runs 1024 cars against 1024 single envs for 40 steps
through autoresets and says whether they agree bit for bit.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium
import numba
import numpy as np

import singletrack.gym  # noqa: F401
from singletrack.gym import kernel as K
from singletrack.model import model_name
from singletrack.simulation import OUTPUT_SCALE
from singletrack.tracks import track_from_dict

ENV_ID = "singletrack/PathFollow-v0"
TARGET_VEHICLE_STEPS = 1e7
TARGET_OVERHEAD = 0.20


def interleaved_best(fns: dict, calls: int, rounds: int) -> dict:
    """Best seconds per call of each function, timed in short blocks of ``calls`` calls that
    take turns for ``rounds`` rounds (on a shared machine the best block is the one least
    disturbed, and every function gets the same chances)."""
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            best[name] = min(best[name], (time.perf_counter() - t0) / calls)
    return best


def straight_track():
    """A 2 km straight with a point every 4 m (the handling circuit's spacing): held actions
    keep every car on the road, so no car restarts while it is timed."""
    points = [[4.0 * k, 0.0] for k in range(501)]
    return track_from_dict({"schema_version": 1, "name": "straight_2km", "width_m": 10.0, "centre_line_m": points})


def driving_envs(n: int, variant: str):
    """n cars of ``variant`` on the straight, reset with seed 0, no episode end in sight."""
    envs = gymnasium.make_vec(
        ENV_ID,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        max_episode_steps=10**9,
        track=straight_track(),
        variant=variant,
    )
    envs.reset(seed=0)
    return envs


def measure_serial(n: int, rounds: int, variant: str) -> dict:
    """The compiled per-car cost on one thread (no thread start-up or scheduling in it): the
    environment's step kernel against the bare physics, both as plain loops over n cars."""
    envs = driving_envs(n, variant)
    c = envs.core
    a = np.zeros((n, 3))
    a[:, 1] = 0.15
    X, U, Yo = c.X.copy(), c.U.copy(), c.Y.copy()
    U[:, 4] = 0.15
    model = model_name(c.p_pool[0])
    step = K.FLEET[False][model]
    raw_serial = K.RAW_STEPS[False][model]

    def kernel():
        step(
            K.STEP, c._no_mask, a, c.p_pool, c.tab_pool, c.x0_pool, c.X, c.U, c.Y, c.E, c.rng, c.tr, c.cfg,
            c.obs, c.reward, c.terminated, c.truncated, c.out, OUTPUT_SCALE,
        )  # fmt: skip

    def raw():
        raw_serial(c.p_pool, c.tab_pool, c.x0_pool, X, U, Yo, c.dt, c.n_sub)

    kernel()
    raw()
    t = interleaved_best({"raw": raw, "kernel": kernel}, 1, rounds)
    return {
        "num_envs": n,
        "raw_vehicle_steps_per_s": n * c.n_sub / t["raw"],
        "kernel_vehicle_steps_per_s": n * c.n_sub / t["kernel"],
        "kernel_overhead": t["kernel"] / t["raw"] - 1.0,
        "overhead_ns_per_car_step": 1e9 * (t["kernel"] - t["raw"]) / n,
    }


def measure(n: int, rounds: int, variant: str) -> dict:
    envs = driving_envs(n, variant)
    core = envs.core
    actions = np.zeros((n, 3), dtype=np.float32)
    actions[:, 1] = 0.15  # about enough to hold 12 m/s
    a64 = actions.astype(np.float64)
    X = core.X.copy()
    U = core.U.copy()
    Yo = core.Y.copy()
    U[:, 4] = 0.15
    raw_kernel = K.RAW_STEPS[core.parallel][model_name(core.p_pool[0])]

    def raw():
        raw_kernel(core.p_pool, core.tab_pool, core.x0_pool, X, U, Yo, core.dt, core.n_sub)

    raw()
    envs.step(actions)
    calls = max(1, 200 // n)  # blocks of a few ms
    t = interleaved_best(
        {"raw": raw, "kernel": lambda: core.step(a64), "env": lambda: envs.step(actions)}, calls, rounds
    )
    row = {"num_envs": n, "parallel": core.parallel, "substeps": core.n_sub}
    for name in ("raw", "kernel", "env"):
        row[f"{name}_env_steps_per_s"] = n / t[name]
        row[f"{name}_vehicle_steps_per_s"] = n * core.n_sub / t[name]
    row["kernel_overhead"] = t["kernel"] / t["raw"] - 1.0
    row["env_overhead"] = t["env"] / t["raw"] - 1.0
    return row


def bit_for_bit(n: int = 1024, steps: int = 40) -> bool:
    """n cars seeded s against n single envs seeded s + i, through next-step autoresets."""
    opts = {"max_episode_steps": 15, "randomisation": True}
    envs = gymnasium.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **opts)
    rng = np.random.default_rng(0)
    acts = rng.uniform(envs.single_action_space.low, envs.single_action_space.high, (steps, n, 3)).astype(np.float32)
    obs0, _ = envs.reset(seed=500)
    trace = [envs.step(acts[t])[:4] for t in range(steps)]
    single = gymnasium.make(ENV_ID, **opts)
    for i in range(n):
        obs, _ = single.reset(seed=500 + i)
        if not np.array_equal(obs, obs0[i]):
            return False
        need_reset = False
        for t in range(steps):
            if need_reset:
                obs, _ = single.reset()
                r, te, tr, need_reset = 0.0, False, False, False
            else:
                obs, r, te, tr, _ = single.step(acts[t, i])
                need_reset = te or tr
            o, rr, tt, uu = trace[t]
            if not (np.array_equal(obs, o[i]) and r == rr[i] and te == tt[i] and tr == uu[i]):
                return False
    return True


def markdown(rows: list[dict]) -> str:
    lines = [
        "| cars | raw kernel vehicle-steps/s | env kernel vehicle-steps/s | `VectorEnv.step` env-steps/s "
        "| `VectorEnv.step` vehicle-steps/s | overhead kernel / step() |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['num_envs']} | {r['raw_vehicle_steps_per_s'] / 1e6:.2f} M | "
            f"{r['kernel_vehicle_steps_per_s'] / 1e6:.2f} M | {r['env_env_steps_per_s']:,.0f} | "
            f"{r['env_vehicle_steps_per_s'] / 1e6:.2f} M | "
            f"{100 * r['kernel_overhead']:+.0f} % / {100 * r['env_overhead']:+.0f} % |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=100, help="timing rounds per figure (best counts)")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--no-check", action="store_true", help="skip the 1024-car bit-for-bit check")
    ap.add_argument(
        "--variant", default="default", help="model variant of the cars: default (wheel model) or thesis (the report's)"
    )
    args = ap.parse_args()
    rows = [measure(n, args.rounds, args.variant) for n in (1, 64, 1024)]
    print(
        f"variant {args.variant}, cores {os.cpu_count()}, "
        f"numba threads {numba.get_num_threads()} ({numba.threading_layer()}), "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    for r in rows:
        print(
            f"N = {r['num_envs']:4d}: raw {r['raw_vehicle_steps_per_s'] / 1e6:6.2f} M vehicle-steps/s | "
            f"env kernel {r['kernel_vehicle_steps_per_s'] / 1e6:6.2f} M ({100 * r['kernel_overhead']:+5.1f} %) | "
            f"step() {r['env_env_steps_per_s']:10,.0f} env-steps/s = "
            f"{r['env_vehicle_steps_per_s'] / 1e6:6.2f} M vehicle-steps/s ({100 * r['env_overhead']:+5.1f} %)"
        )
    one = measure_serial(1024, max(10, args.rounds // 5), args.variant)
    print(
        f"one thread, 1024 cars: raw {one['raw_vehicle_steps_per_s'] / 1e6:.2f} M vehicle-steps/s, env kernel "
        f"{one['kernel_vehicle_steps_per_s'] / 1e6:.2f} M ({100 * one['kernel_overhead']:+.1f} %, "
        f"{one['overhead_ns_per_car_step']:.0f} ns per car and control step)"
    )
    big = rows[-1]
    speed_met = "met" if big["env_vehicle_steps_per_s"] >= TARGET_VEHICLE_STEPS else "not met"
    overhead_met = "met" if big["env_overhead"] <= TARGET_OVERHEAD else "not met"
    print(
        f"target: >= {TARGET_VEHICLE_STEPS:.0e} vehicle-steps/s at N = 1024: "
        f"{big['env_vehicle_steps_per_s']:.3g} ({speed_met}); "
        f"overhead <= {100 * TARGET_OVERHEAD:.0f} %: {100 * big['env_overhead']:.1f} % ({overhead_met})"
    )
    result = {"variant": args.variant, "rows": rows, "one_thread_1024": one, "load_1min": os.getloadavg()[0]}
    if not args.no_check:
        t0 = time.perf_counter()
        same = bit_for_bit()
        print(
            f"1024 cars vs 1024 single envs, 40 steps through autoresets: {'bit for bit' if same else 'DIFFERENT'} "
            f"({time.perf_counter() - t0:.1f} s)"
        )
        result["bit_for_bit_1024"] = same
    if args.markdown:
        print(markdown(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
