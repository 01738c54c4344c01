"""singletrack benchmark: every figure of the issue "Fast", measured in one run.

    python benchmarks/bench.py              # full run, a few minutes (a cold compile included)
    python benchmarks/bench.py --quick      # fewer repeats, no cold start: about a minute
    python benchmarks/bench.py --markdown   # also print the table as Markdown (for the README)
    python benchmarks/bench.py --json FILE  # and write the raw figures

It prints, on this machine: microseconds per ``Simulator.step()`` call (and
per allocation-free ``step_array``), steps per second and real-time factor of
``simulate()`` on test1 at dt = 1 ms, batch vehicle-steps per second on all
cores, cold start (fresh process, empty numba cache) and warm start (cache
filled) to the first test1 result, peak memory, and CommonRoad's single-track
model (``pip install commonroad-vehicle-models``; its ``vehicle_dynamics_st``
with a plain-Python fixed-step RK4 at 1 ms) driven through the same 100 s, with
the ratio. Each figure stands next to its target. Targets are goals, not tests.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from itertools import pairwise
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba

    info = {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }
    try:
        info["load_1min"] = round(os.getloadavg()[0], 2)
    except OSError:
        pass
    return info


# ---- start-up --------------------------------------------------------------------------------------

_START_CHILD = r"""
import time, sys
t0 = float(sys.argv[1])
import singletrack
r = singletrack.simulate("test1")
t1 = time.time()
assert len(r) == 100001
print(repr(t1 - t0))
"""


def start_time(cache_dir: str | None) -> tuple[float, float]:
    """Seconds from launching a fresh interpreter to the first test1 result, and
    that process's peak resident memory [MiB]; ``cache_dir`` None: the package's own cache."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    t0 = time.time()
    proc = subprocess.Popen(
        [sys.executable, "-c", _START_CHILD, repr(t0)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _, status, usage = os.wait4(proc.pid, 0)
    out = proc.stdout.read()
    err = proc.stderr.read()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"start-up child failed: {err[-1000:]}")
    rss_mib = usage.ru_maxrss / 1024.0  # Linux: KiB
    return float(out.strip().splitlines()[-1]), rss_mib


# ---- the library ----------------------------------------------------------------------------------


def bench_step(repeats: int) -> tuple[float, float, float]:
    """us per Simulator.step(mapping) and per step_array(u, out), driving at
    part throttle in 2nd gear with a gentle weave (the state keeps changing);
    and the CPU time per step(mapping) call."""
    import singletrack
    from singletrack.signals import INPUT_NAMES

    sim = singletrack.Simulator()
    n = 20000
    inputs = [
        {
            "manual_gear_stick": 2,
            "clutch_pedal": 0.0,
            "throttle_pedal": 0.3,
            "steering_wheel": 0.05 * math.sin(0.01 * k),
        }
        for k in range(n)
    ]
    best_map = math.inf
    cpu_map = math.inf
    for _ in range(repeats):
        sim.reset()
        t = time.perf_counter()
        c = time.process_time()
        for d in inputs:
            sim.step(d)
        best_map = min(best_map, (time.perf_counter() - t) / n)
        cpu_map = min(cpu_map, (time.process_time() - c) / n)
    u = np.zeros(len(INPUT_NAMES))
    u[INPUT_NAMES.index("contact_key")] = 1.0
    u[INPUT_NAMES.index("manual_gear_stick")] = 2.0
    u[INPUT_NAMES.index("throttle_pedal")] = 0.3
    out = np.zeros(len(singletrack.OUTPUT_NAMES))
    i_steer = INPUT_NAMES.index("steering_wheel")
    steer = [0.05 * math.sin(0.01 * k) for k in range(n)]
    best_arr = math.inf
    step_array = sim.step_array
    for _ in range(repeats):
        sim.reset()
        t = time.perf_counter()
        for s in steer:
            u[i_steer] = s
            step_array(u, out)
        best_arr = min(best_arr, (time.perf_counter() - t) / n)
    return best_map * 1e6, best_arr * 1e6, cpu_map * 1e6


def bench_simulate(repeats: int, vehicle=None, variant=None) -> tuple[float, float, int]:
    """Best wall time and best CPU time of a whole simulate('test1') call at
    dt = 1 ms (scenario and vehicle loading, output allocation and the compiled
    loop), and its rows. On a shared machine the CPU time is the steadier one."""
    import singletrack

    r = singletrack.simulate("test1", vehicle=vehicle, variant=variant, dt=0.001)
    best = math.inf
    cpu = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        c = time.process_time()
        r = singletrack.simulate("test1", vehicle=vehicle, variant=variant, dt=0.001)
        best = min(best, time.perf_counter() - t)
        cpu = min(cpu, time.process_time() - c)
    return best, cpu, len(r)


def bench_loop(repeats: int) -> float:
    """ns per step of the compiled test1 loop alone (``PreparedRun.run``: output
    allocation and the loop; scenario and vehicle already loaded)."""
    from singletrack.simulation import PreparedRun

    run = PreparedRun("test1", dt=0.001)
    run.run()
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        run.run()
        best = min(best, time.perf_counter() - t)
    return best / (run.n_rows - 1) * 1e9


#: A steady circle: drive off in first gear, steer in over 5 s and hold it at part throttle.
CIRCLE = {
    "name": "steady_circle",
    "duration_s": 40.0,
    "inputs": {
        "contact_key": 1,
        "manual_gear_stick": [[0, 0], [0.5, 1]],
        "clutch_pedal": [[0, 1], [1.0, 1], [3.0, 0]],
        "throttle_pedal": [[0, 0], [1.0, 0], [3.0, 0.3]],
        "steer_deg": [[0, 0], [5, 0], [10, 4]],
    },
}


def bench_circle(repeats: int) -> float:
    """CPU ns per step of the compiled loop over the steady circle (``CIRCLE``): the
    cornering part, where every tyre works in combined slip."""
    from singletrack.scenario import scenario_from_dict
    from singletrack.simulation import PreparedRun

    run = PreparedRun(scenario_from_dict(CIRCLE, "steady_circle"), dt=0.001)
    run.run()
    best = math.inf
    for _ in range(repeats):
        c = time.process_time()
        run.run()
        best = min(best, time.process_time() - c)
    return best / (run.n_rows - 1) * 1e9


# ---- the libm floor: transcendental calls per step x what one call costs ------------------------------

LIBM = ("atan", "atan2", "sin", "cos", "tan", "exp", "expm1", "sqrt")

_COUNT_CHILD = r"""
import json, math, sys
counts = {}
def counted(name, f):
    def g(*a):
        counts[name] = counts.get(name, 0) + 1
        return f(*a)
    return g
for name in sys.argv[2].split(","):
    setattr(math, name, counted(name, getattr(math, name)))
import singletrack
from singletrack.scenario import scenario_from_dict
scenario = json.loads(sys.argv[1]) if sys.argv[1] != "test1" else "test1"
if scenario != "test1":
    scenario = scenario_from_dict(scenario, "circle")
r = singletrack.simulate(scenario, dt=0.01)
print(json.dumps({"steps": len(r) - 1, "counts": counts}))
"""


def libm_counts(scenario) -> dict[str, float]:
    """Calls per step of each ``math`` function in the step of the default car, counted by
    running the step as plain Python (``SINGLETRACK_JIT=0``, the same source) in a child whose
    ``math`` functions count their calls; dt = 10 ms to keep it short (the count per step does
    not depend on dt). ``**`` (integer powers: multiplications) is not counted."""
    env = dict(os.environ, SINGLETRACK_JIT="0")
    arg = "test1" if scenario == "test1" else json.dumps(scenario)
    out = subprocess.run(
        [sys.executable, "-c", _COUNT_CHILD, arg, ",".join(LIBM)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    data = json.loads(out.strip().splitlines()[-1])
    return {k: v / data["steps"] for k, v in data["counts"].items()}


def libm_costs(n: int = 2_000_000) -> dict[str, float]:
    """CPU ns per call of each ``LIBM`` function, compiled (numba, the same libm the model
    calls), over arguments that change every call (a sum keeps the calls from being dropped),
    minus the cost of the loop with the call replaced by its argument."""
    import numba

    def make(fn):
        @numba.njit(cache=False)
        def loop(n):
            acc = 0.0
            x = 0.1
            for _ in range(n):
                acc += fn(x)
                x += 1e-7
            return acc

        return loop

    def ident(x):
        return x

    funcs = {
        "atan": lambda x: math.atan(x),
        "atan2": lambda x: math.atan2(x, 1.0 - x),
        "sin": lambda x: math.sin(x),
        "cos": lambda x: math.cos(x),
        "tan": lambda x: math.tan(x),
        "exp": lambda x: math.exp(x),
        "expm1": lambda x: math.expm1(x),
        "sqrt": lambda x: math.sqrt(x),
    }

    def cost(loop) -> float:
        loop(10)
        best = math.inf
        for _ in range(3):
            c = time.process_time()
            loop(n)
            best = min(best, time.process_time() - c)
        return best / n * 1e9

    base = cost(make(numba.njit(ident)))
    return {k: max(0.0, cost(make(numba.njit(f))) - base) for k, f in funcs.items()}


def bench_batch(repeats: int, threads: int | None = None) -> tuple[float, int, int]:
    """Vehicle-steps per second of one compiled batch of test1 jobs (dt = 1 ms,
    summaries only) over ``threads`` cores (all by default)."""
    import numba

    from singletrack.batch import Job, run_jobs_here

    cores = threads or numba.config.NUMBA_NUM_THREADS
    n_jobs = 4 * cores
    jobs = [Job("test1", overrides={"body.mass_kg": 1300.0 + 20.0 * i}, dt=0.001) for i in range(n_jobs)]
    run_jobs_here(jobs[:cores], threads=threads)
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        run_jobs_here(jobs, traces=False, threads=threads)
        best = min(best, time.perf_counter() - t)
    return n_jobs * 100001 / best, n_jobs, cores


def bench_sweep() -> tuple[float, int]:
    """End to end: the 200-job mass x friction sweep file on the process pool
    (starting the worker processes included, compiling not)."""
    from singletrack.batch import load_sweep, run_sweep, warm_up

    sweep = load_sweep(HERE / "sweeps" / "mass_friction.toml")
    warm_up()  # fills the cache if the code changed, so the workers only load it
    t = time.perf_counter()
    table, _ = run_sweep(sweep, None)
    return time.perf_counter() - t, len(table["job"])


# ---- CommonRoad's single-track model ----------------------------------------------------------------


def _piecewise(points, t):
    """Linear interpolation in [(t, v), ...], held at the ends."""
    if t <= points[0][0]:
        return points[0][1]
    for (t0, v0), (t1, v1) in pairwise(points):
        if t <= t1:
            return v0 if t1 == t0 else v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    return points[-1][1]


def bench_commonroad(duration_s: float = 100.0, dt: float = 0.001):
    """CommonRoad ST (vehicle 2 = BMW 320i) through a test1-like 100 s drive with
    a plain-Python fixed-step RK4 at 1 ms, states recorded every step.

    Inputs are CommonRoad's own (steering-angle rate, longitudinal
    acceleration): drive off at 10-12 s to about 18 m/s by 20 s, roll out, 2 deg
    road-wheel step steer at 30 s (as a 0.1 s steering-rate pulse), brake to a
    stop from 60 s. Returns (us per step, steps, final state) or None if the
    package is not installed."""
    try:
        from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
        from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st
    except ImportError:
        return None
    p = parameters_vehicle2()
    accel = [(0, 0.0), (10, 0.0), (12, 2.0), (19.5, 2.0), (20, -0.1), (60, -0.1), (62, -3.0), (100, -3.0)]
    steer_rate = [
        (0, 0.0),
        (30, 0.0),
        (30.001, math.radians(2.0) / 0.1),
        (30.1, math.radians(2.0) / 0.1),
        (30.101, 0.0),
        (100, 0.0),
    ]
    f = vehicle_dynamics_st
    h = dt
    n = int(round(duration_s / dt))
    x = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    u_steps = [[_piecewise(steer_rate, k * dt), _piecewise(accel, k * dt)] for k in range(n)]
    record = []
    t = time.perf_counter()
    for k in range(n):
        u = u_steps[k]
        if x[3] <= 0.0 and u[1] < 0.0:  # a stopped car does not reverse under braking
            u = [u[0], 0.0]
            x[3] = 0.0
        k1 = f(x, u, p)
        k2 = f([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)], u, p)
        k3 = f([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)], u, p)
        k4 = f([a + h * b for a, b in zip(x, k3, strict=True)], u, p)
        x = [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)]
        record.append(x)
    el = time.perf_counter() - t
    return el / n * 1e6, n, x


# ---- report -----------------------------------------------------------------------------------------


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _fmt(v: float, unit: str) -> str:
    if unit in ("x", "steps/s", "vehicle-steps/s"):
        return f"{v:,.0f} {unit}" if v >= 100 else f"{v:.1f} {unit}"
    if unit in ("s",):
        return f"{v:.2f} {unit}"
    return f"{v:.3g} {unit}" if v < 10 else f"{v:,.0f} {unit}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and no cold start")
    ap.add_argument("--markdown", action="store_true", help="also print the table as Markdown")
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    args = ap.parse_args(argv)
    repeats = 2 if args.quick else 5
    rows: list[tuple[str, float, str, str, bool | None]] = []  # (what, value, unit, target, met)

    info = machine()
    print("singletrack benchmark")
    print("machine: " + ", ".join(f"{k} {v}" for k, v in info.items()))
    print("measuring (targets are goals, never asserted) ...", flush=True)

    # start-up first, in fresh processes: a cold cache folder, then the same folder warm;
    # --quick skips the cold start (a minute of compiling) and starts warm from the package cache
    cold = cold_rss = None
    if args.quick:
        import singletrack

        singletrack.simulate("test1", dt=0.05)  # fills the package cache if the code changed
        warm, warm_rss = start_time(None)
        warm = min(warm, start_time(None)[0])
    else:
        cache = tempfile.mkdtemp(prefix="singletrack_bench_cache_")
        try:
            cold, cold_rss = start_time(cache)
            warm = min(start_time(cache)[0] for _ in range(3))
            warm_rss = start_time(cache)[1]
        finally:
            shutil.rmtree(cache, ignore_errors=True)

    import singletrack  # noqa: F401  (this process: compiled from the package cache)

    load_before = _load()
    step_us, step_array_us, step_cpu_us = bench_step(repeats)
    rows.append(("Simulator.step(mapping), per call", step_us, "us", "<= 3 us", step_us <= 3.0))
    rows.append(("  the same, CPU time per call", step_cpu_us, "us", "", None))
    rows.append(("Simulator.step_array(u, out), per call", step_array_us, "us", "", None))

    wall, cpu, n_rows = bench_simulate(repeats)
    ns_step = wall / (n_rows - 1) * 1e9
    rtf = 100.0 / wall
    rows.append(("simulate(test1), dt 1 ms, one core: per step", ns_step, "ns", "<= 200 ns", ns_step <= 200.0))
    rows.append(("  the same, CPU time per step", cpu / (n_rows - 1) * 1e9, "ns", "", None))
    rows.append(("simulate(test1), dt 1 ms: steps per second", (n_rows - 1) / wall, "steps/s", "", None))
    rows.append(("simulate(test1), dt 1 ms: real-time factor", rtf, "x", ">= 5,000 x", rtf >= 5000.0))
    loop_ns = bench_loop(repeats)
    rows.append(("  the compiled loop alone (PreparedRun.run), per step", loop_ns, "ns", "", None))

    wall_w, cpu_w, n_w = bench_simulate(repeats, "toyota_rav4_2017")
    rtf_w = 100.0 / wall_w
    rows.append(("simulate(test1), RAV4 (front drive, converter), per step", wall_w / (n_w - 1) * 1e9, "ns", "", None))
    rows.append(("  the same, CPU time per step", cpu_w / (n_w - 1) * 1e9, "ns", "", None))
    rows.append(("  the same: real-time factor", rtf_w, "x", ">= 3,000 x", rtf_w >= 3000.0))
    circle_ns = bench_circle(repeats)
    rows.append(("steady circle (cornering, combined slip), compiled loop, CPU per step", circle_ns, "ns", "", None))
    wall_t, cpu_t, n_t = bench_simulate(repeats, variant="thesis")
    rows.append(("simulate(test1), thesis car, per step", wall_t / (n_t - 1) * 1e9, "ns", "", None))
    rows.append(("  the same, CPU time per step", cpu_t / (n_t - 1) * 1e9, "ns", "", None))
    sys.path.insert(0, str(HERE))
    import commonroad_std

    std_ns, std_py_ns = commonroad_std.bench(100.0 if not args.quick else 20.0, 2.0)
    rows.append(("CommonRoad STD (wheel speeds + MF combined), numba, RK4 1 ms: per step", std_ns, "ns", "", None))
    rows.append(("  its plain-Python form: per step", std_py_ns, "ns", "", None))
    std_euler_ns = commonroad_std.bench_euler(100.0 if not args.quick else 20.0)
    rows.append(("CommonRoad STD, numba, explicit Euler 1 ms: per step", std_euler_ns, "ns", "", None))
    rows.append(
        (
            "wheel model CPU per step / compiled STD peer",
            cpu_w / (n_w - 1) * 1e9 / std_ns,
            "x",
            "<= 1 x",
            cpu_w / (n_w - 1) * 1e9 <= std_ns,
        )
    )

    costs = libm_costs(500_000 if args.quick else 2_000_000)
    for label, scen in (("test1", "test1"), ("steady circle", CIRCLE)):
        counts = libm_counts(scen)
        floor = sum(counts[k] * costs[k] for k in counts)
        calls = ", ".join(f"{counts[k]:.0f} {k}" for k in LIBM if counts.get(k))
        rows.append((f"libm floor of the step, {label}: {calls}", floor, "ns", "", None))
    rows.append(
        (
            "  cost per call: " + ", ".join(f"{k} {costs[k]:.1f}" for k in LIBM) + " ns",
            sum(costs.values()) / len(costs),
            "ns",
            "(mean)",
            None,
        )
    )

    vps, n_jobs, cores = bench_batch(repeats)
    rows.append(
        (
            f"batch, {n_jobs} test1 jobs on {cores} cores",
            vps,
            "vehicle-steps/s",
            ">= 2e7 on 2 cores",
            vps >= 2e7 if cores <= 2 else vps >= 1e7 * cores,
        )
    )
    vps1, _, _ = bench_batch(max(1, repeats // 2), threads=1)
    rows.append(("batch on 1 core", vps1, "vehicle-steps/s", "", None))

    sweep_s, sweep_jobs = bench_sweep()
    rows.append((f"sweep file mass_friction.toml, {sweep_jobs} jobs, process pool, end to end", sweep_s, "s", "", None))

    if cold is not None:
        rows.append(("cold start to first test1 result (fresh process, empty cache)", cold, "s", "", None))
    rows.append(("warm start to first test1 result (cache filled)", warm, "s", "<= 1.5 s", warm <= 1.5))
    rows.append(("peak memory, warm-start process (import + test1 at 1 ms)", warm_rss, "MiB", "", None))
    if cold_rss is not None:
        rows.append(("peak memory, cold-start process (with compilation)", cold_rss, "MiB", "", None))
    rows.append(
        (
            "peak memory, this benchmark process",
            resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "MiB",
            "",
            None,
        )
    )

    cr = bench_commonroad()
    if cr is None:
        print("CommonRoad line skipped: pip install commonroad-vehicle-models (not a singletrack dependency)")
    else:
        cr_us, cr_n, _ = cr
        ratio = (cr_us * 1e-6) / (wall / (n_rows - 1))
        rows.append(("CommonRoad ST, plain-Python RK4 at 1 ms, per step", cr_us, "us", "", None))
        rows.append(("CommonRoad ST: real-time factor", 1e-3 / (cr_us * 1e-6), "x", "", None))
        rows.append(("step rate singletrack simulate() / CommonRoad ST", ratio, "x", ">= 50 x", ratio >= 50.0))

    info["load_1min_after"] = _load()
    info["load_1min_before"] = load_before
    width = max(len(r[0]) for r in rows)
    print()
    print(f"{'measurement':{width}s}  {'value':>24s}  {'target':18s}  met")
    for what, v, unit, target, met in rows:
        mark = "" if met is None else ("yes" if met else "NO")
        print(f"{what:{width}s}  {_fmt(v, unit):>24s}  {target:18s}  {mark}")
    missed = [r[0] for r in rows if r[4] is False]
    print()
    print(
        f"load average (1 min): {load_before} before, {info['load_1min_after']} after "
        f"({info['cores']} cores; above about 0.5 the wall-clock figures are inflated, the CPU-time lines less so)"
    )
    print("all targets met" if not missed else "missed: " + "; ".join(missed))
    if args.markdown:
        print()
        print(
            f"Measured on: {info['cpu']}, {info['cores']} cores, {info['os']}, Python {info['python']}, "
            f"numpy {info['numpy']}, numba {info['numba']}; load average {info['load_1min_before']} "
            f"before, {info['load_1min_after']} after."
        )
        print()
        print("| measurement | value | target | met |")
        print("|---|---:|---|---|")
        for what, v, unit, target, met in rows:
            mark = "" if met is None else ("yes" if met else "**no**")
            print(f"| {what} | {_fmt(v, unit)} | {target} | {mark} |")
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "machine": info,
                    "rows": [
                        {"measurement": w, "value": v, "unit": u, "target": t, "met": m} for w, v, u, t, m in rows
                    ],
                },
                indent=2,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
