"""Many runs: compiled batches over vehicles, process pools, Dask, sweep files.

``simulate_many(jobs)`` runs many (scenario, vehicle) jobs. Jobs that share a
step and a number of rows are packed into one compiled batch whose outer loop
is a numba ``prange`` over the jobs, so one process uses all its cores without
pickling anything. Chunks of jobs go to any ``concurrent.futures`` executor
(a process pool by default) or a Dask client, for many cores or many machines.

Every job is computed alone, with exactly the code ``simulate()`` runs, so its
result does not depend on how the jobs were grouped or where they ran:
the same job gives bit-for-bit the same trace and summary everywhere.

Each job runs ``simulation.run_loop_path`` itself, the loop of ``simulate()``,
in chunks; every chunk is folded into a summary of the job
(``SUMMARY_NAMES``: peak lateral acceleration, stopping distance, final speed,
...) while still in cache, so a sweep of thousands of jobs needs no traces in
memory: one scratch trace per thread.

Sweep files (``load_sweep``) name a scenario and vehicle-parameter keys with
values, as a full grid or a seeded random sample; ``run_sweep`` turns one into
a table with a row per job, written as Parquet or CSV by ``write_table``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from ._jit import JIT_ENABLED, jit, jit_parallel, prange
from .errors import ScenarioError, SingletrackError
from .files import parse_toml, read_text, replaced_when_complete
from .inputs import check_dt
from .names import check_name, name_problem
from .params import SCHEMA, VARIANTS, load_vehicle
from .path_driver import driver_params
from .progress import ProgressBar  # noqa: F401  (re-exported: singletrack.batch.ProgressBar)
from .results import Result
from .scenario import load_scenario
from .signals import N_INPUTS, N_OUTPUTS, Y
from .simulation import OUTPUT_SCALE, PreparedRun, check_run_size, n_rows_for, resolve_run, run_loop_path

N_CHANNELS = N_INPUTS + 1
#: Rows per call of the simulation loop; a chunk (about 300 kB) is summarised while in cache.
CHUNK_ROWS = 1024

if JIT_ENABLED:
    from numba import get_thread_id
else:

    def get_thread_id():
        return 0


#: Per-job summary columns, computed inside the compiled loop (edge units).
SUMMARY_NAMES = (
    "peak_ay_mps2",  # max |a_y| over the run
    "peak_ax_mps2",  # max a_x (strongest acceleration)
    "min_ax_mps2",  # min a_x (strongest deceleration, negative)
    "max_speed_mps",  # max sqrt(vx^2 + vy^2)
    "final_speed_mps",  # vx of the last row
    "final_distance_m",  # roll-out distance of the last row
    "final_x_m",
    "final_y_m",
    "peak_yaw_rate_dps",  # max |yaw rate|
    "peak_beta_deg",  # max |body slip angle| while moving (> MOVING_MPS; undefined at rest)
    "max_engine_speed_rpm",
    "brake_start_s",  # first row where the brakes apply a force while moving; NaN if none
    "brake_start_speed_mps",  # |vx| at that row (moving: |vx| > MOVING_MPS)
    "stop_time_s",  # first row after brake_start_s with vx == 0; NaN if it never stops
    "stopping_distance_m",  # distance from brake_start_s to stop_time_s; NaN if it never stops
)
N_SUMMARY = len(SUMMARY_NAMES)
M = {n: i for i, n in enumerate(SUMMARY_NAMES)}
(
    M_PEAK_AY,
    M_PEAK_AX,
    M_MIN_AX,
    M_MAX_SPEED,
    M_FINAL_SPEED,
    M_FINAL_DIST,
    M_FINAL_X,
    M_FINAL_Y,
    M_PEAK_YAW,
    M_PEAK_BETA,
    M_MAX_RPM,
    M_BRAKE_T,
    M_BRAKE_V,
    M_STOP_T,
    M_STOP_D,
) = range(N_SUMMARY)

#: Speed above which a car counts as moving when the brake goes on [m/s].
MOVING_MPS = 0.5


# --------------------------------------------------------------------------------------------
# The compiled kernels
# --------------------------------------------------------------------------------------------


@jit
def summarize_rows(out, k0, k1, summary, state):
    """Fold rows k0 ... k1 - 1 of a trace (edge units) into the running summary.

    ``state``: [braking (0/1), stopped (0/1), distance at brake onset]."""
    for k in range(k0, k1):
        ay = abs(out[k, Y.AY_MPS2])
        if ay > summary[M_PEAK_AY]:
            summary[M_PEAK_AY] = ay
        ax = out[k, Y.AX_MPS2]
        if ax > summary[M_PEAK_AX]:
            summary[M_PEAK_AX] = ax
        if ax < summary[M_MIN_AX]:
            summary[M_MIN_AX] = ax
        vx = out[k, Y.VX_MPS]
        vy = out[k, Y.VY_MPS]
        sp = math.sqrt(vx * vx + vy * vy)
        if sp > summary[M_MAX_SPEED]:
            summary[M_MAX_SPEED] = sp
        r = abs(out[k, Y.YAW_RATE_DPS])
        if r > summary[M_PEAK_YAW]:
            summary[M_PEAK_YAW] = r
        beta = abs(out[k, Y.BETA_DEG])
        if sp > MOVING_MPS and beta > summary[M_PEAK_BETA]:
            summary[M_PEAK_BETA] = beta
        if out[k, Y.ENGINE_SPEED_RPM] > summary[M_MAX_RPM]:
            summary[M_MAX_RPM] = out[k, Y.ENGINE_SPEED_RPM]
        dist = out[k, Y.DISTANCE_M]
        if state[0] == 0.0:
            if out[k, Y.BRAKE_FORCE_N] > 0.0 and abs(vx) > MOVING_MPS:
                state[0] = 1.0
                state[2] = dist
                summary[M_BRAKE_T] = out[k, Y.TIME_S]
                summary[M_BRAKE_V] = abs(vx)
        elif state[1] == 0.0 and vx == 0.0:
            state[1] = 1.0
            summary[M_STOP_T] = out[k, Y.TIME_S]
            summary[M_STOP_D] = dist - state[2]


@jit
def job_loop(
    p,
    tab,
    x0,
    x,
    times,
    values,
    offsets,
    hold,
    driver,
    n_rows,
    dt,
    scale,
    out,
    summary,
    path_x,
    path_y,
    path_params,
    path_state,
):
    """One job, all rows: ``simulation.run_loop_path`` itself (so the trace is
    bit-identical to ``simulate()``), called in chunks of ``CHUNK_ROWS`` rows,
    each folded into the summary while it is still in cache. ``out`` has
    ``n_rows`` rows: the job's trace, or a scratch buffer reused by the next job."""
    cursors = offsets[:N_CHANNELS].copy()
    driver_state = np.zeros(1)
    state = np.zeros(3)
    for i in range(N_SUMMARY):
        summary[i] = 0.0
    summary[M_MIN_AX] = math.inf
    summary[M_PEAK_AX] = -math.inf
    summary[M_BRAKE_T] = math.nan
    summary[M_BRAKE_V] = math.nan
    summary[M_STOP_T] = math.nan
    summary[M_STOP_D] = math.nan
    k0 = 0
    while k0 < n_rows:
        k1 = min(n_rows, k0 + CHUNK_ROWS)
        run_loop_path(
            p,
            tab,
            x0,
            x,
            times,
            values,
            offsets,
            hold,
            driver,
            k0,
            k1,
            dt,
            scale,
            out,
            cursors,
            driver_state,
            path_x,
            path_y,
            path_params,
            path_state,
        )
        summarize_rows(out, k0, k1, summary, state)
        k0 = k1
    last = n_rows - 1
    summary[M_FINAL_SPEED] = out[last, Y.VX_MPS]
    summary[M_FINAL_DIST] = out[last, Y.DISTANCE_M]
    summary[M_FINAL_X] = out[last, Y.X_M]
    summary[M_FINAL_Y] = out[last, Y.Y_M]


@jit_parallel
def batch_parallel(
    P,
    TAB,
    X0,
    X,
    times,
    values,
    OFFSETS,
    HOLD,
    DRIVER,
    n_rows,
    dt,
    scale,
    OUT,
    record,
    SCRATCH,
    SUMMARY,
    path_x,
    path_y,
    PATH_OFFSETS,
    PATH_PARAMS,
    PATH_STATE,
):
    """All jobs of a batch, ``prange`` over the jobs; without traces each
    thread reuses its own scratch trace (``SCRATCH[thread id]``)."""
    for j in prange(P.shape[0]):
        buf = OUT[j] if record else SCRATCH[get_thread_id()]
        job_loop(
            P[j],
            TAB[j],
            X0[j],
            X[j],
            times,
            values,
            OFFSETS[j],
            HOLD[j],
            DRIVER[j] != 0,
            n_rows,
            dt,
            scale,
            buf,
            SUMMARY[j],
            path_x[PATH_OFFSETS[j] : PATH_OFFSETS[j + 1]],
            path_y[PATH_OFFSETS[j] : PATH_OFFSETS[j + 1]],
            PATH_PARAMS[j],
            PATH_STATE[j],
        )


@jit
def batch_serial(
    P,
    TAB,
    X0,
    X,
    times,
    values,
    OFFSETS,
    HOLD,
    DRIVER,
    n_rows,
    dt,
    scale,
    OUT,
    record,
    SCRATCH,
    SUMMARY,
    path_x,
    path_y,
    PATH_OFFSETS,
    PATH_PARAMS,
    PATH_STATE,
):
    """The same batch on one thread: safe where many threads of one process
    call it at once (a multi-threaded Dask worker), which numba's default
    threading layer does not allow for a parallel kernel."""
    for j in range(P.shape[0]):
        buf = OUT[j] if record else SCRATCH[0]
        job_loop(
            P[j],
            TAB[j],
            X0[j],
            X[j],
            times,
            values,
            OFFSETS[j],
            HOLD[j],
            DRIVER[j] != 0,
            n_rows,
            dt,
            scale,
            buf,
            SUMMARY[j],
            path_x[PATH_OFFSETS[j] : PATH_OFFSETS[j + 1]],
            path_y[PATH_OFFSETS[j] : PATH_OFFSETS[j + 1]],
            PATH_PARAMS[j],
            PATH_STATE[j],
        )


# --------------------------------------------------------------------------------------------
# Jobs
# --------------------------------------------------------------------------------------------


@dataclass
class Job:
    """One run: a scenario, a vehicle (name, path or :class:`Vehicle`), and
    optionally parameter overrides in file units (``{"body.mass_kg": 1500}``),
    a variant and a step. ``tag`` travels with the job untouched."""

    scenario: Any
    vehicle: Any = None
    overrides: dict[str, Any] = field(default_factory=dict)
    variant: str | None = None
    dt: float | None = None
    tag: Any = None


@dataclass
class JobResult:
    """What a job gives back: its summary (``SUMMARY_NAMES``) and, when traces
    were asked for, the full :class:`Result`."""

    job: Job
    summary: dict[str, float]
    result: Result | None = None


def as_job(item: Any) -> Job:
    """A :class:`Job` from a Job, a (scenario, vehicle[, overrides]) tuple, a
    mapping with Job's fields, or a bare scenario."""
    if isinstance(item, Job):
        return item
    if isinstance(item, Mapping):
        unknown = set(item) - {"scenario", "vehicle", "overrides", "variant", "dt", "tag"}
        if unknown:
            raise ScenarioError(
                f"job {dict(item)!r}: unknown field(s) {', '.join(sorted(unknown))} "
                "(allowed: scenario, vehicle, overrides, variant, dt, tag)"
            )
        if "scenario" not in item:
            raise ScenarioError(f"job {dict(item)!r}: 'scenario' is required")
        return Job(**item)
    if isinstance(item, tuple):
        if not 1 <= len(item) <= 3:
            raise ScenarioError(f"job {item!r}: a tuple must be (scenario, vehicle[, overrides])")
        return Job(*item)
    return Job(item)


def _prepare(job: Job, cache: dict | None = None) -> PreparedRun:
    """The job's PreparedRun. ``cache`` keeps scenario and vehicle files parsed
    once per call of ``run_jobs_here`` (files are parsed and checked in about
    1.4 ms, more than a short job runs), keyed by name or path as given."""
    cache = {} if cache is None else cache

    def cached(kind, key, load):
        if not isinstance(key, (str, Path)) and key is not None:
            return load(key)  # already a Scenario / Vehicle object
        k = (kind, str(key))
        if k not in cache:
            cache[k] = load(key)
        return cache[k]

    scenario = cached("scenario", job.scenario, load_scenario)
    vehicle = job.vehicle if job.vehicle is not None else scenario.vehicle
    vehicle = cached("vehicle", vehicle, load_vehicle)
    if job.overrides:
        vehicle = vehicle.with_values(dict(job.overrides))
    return PreparedRun(scenario, vehicle, job.variant, job.dt)


def check_job(job: Job, cache: dict) -> None:
    """Everything about a job that can be wrong before it runs (the scenario and
    vehicle files, the overrides, variant, dt and size), checked in this process:
    a typo is one line here instead of a traceback from a worker. Cheaper than
    preparing the run (no packing)."""
    scenario = load_scenario(job.scenario) if not isinstance(job.scenario, (str, Path)) else None
    if scenario is None:
        key = ("scenario", str(job.scenario))
        if key not in cache:
            cache[key] = load_scenario(job.scenario)
        scenario = cache[key]
    vehicle = job.vehicle if job.vehicle is not None else scenario.vehicle
    if isinstance(vehicle, (str, Path)) or vehicle is None:
        key = ("vehicle", str(vehicle))
        if key not in cache:
            cache[key] = load_vehicle(vehicle)
        vehicle = cache[key]
    else:
        vehicle = load_vehicle(vehicle)
    if job.overrides:
        vehicle = vehicle.with_values(dict(job.overrides))
    variant = job.variant if job.variant is not None else (scenario.variant or "default")
    if variant not in VARIANTS:
        raise ScenarioError(f"variant = {variant!r}: allowed values are {', '.join(VARIANTS)}")
    _sc, _veh, _var, dt = resolve_run(scenario, vehicle, variant, job.dt)
    check_run_size(n_rows_for(scenario.duration_s, dt), scenario.source)


def _run_prepared(
    runs: Sequence[PreparedRun], traces: bool, parallel: bool
) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Run prepared jobs that share dt and n_rows as one compiled batch."""
    n = len(runs)
    n_rows = runs[0].n_rows
    dt = runs[0].dt
    if traces:
        check_run_size(n_rows, f"{n} jobs of {runs[0].scenario.source}", tables=n)
    P = np.stack([r.p for r in runs])
    TAB = np.stack([r.tab for r in runs])
    X0 = np.stack([r.x0 for r in runs])
    X = X0.copy()
    # all channels of all jobs in one pair of arrays; per-job offsets into it
    times = np.concatenate([r.channels.times for r in runs])
    values = np.concatenate([r.channels.values for r in runs])
    OFFSETS = np.empty((n, N_CHANNELS + 1), dtype=np.int64)
    base = 0
    for j, r in enumerate(runs):
        OFFSETS[j] = r.channels.offsets + base
        base += r.channels.times.shape[0]
    HOLD = np.stack([r.channels.hold for r in runs])
    DRIVER = np.asarray([1 if r.channels.driver else 0 for r in runs], dtype=np.int64)
    if traces:
        OUT = np.empty((n, n_rows, N_OUTPUTS))
        SCRATCH = np.empty((1, 1, N_OUTPUTS))
    else:
        OUT = np.empty((1, 1, N_OUTPUTS))
        n_scratch = 1
        if parallel and JIT_ENABLED:
            import numba

            n_scratch = numba.get_num_threads()
        # one trace per thread (thread ids are 0 ... threads - 1); pages are touched only where used
        SCRATCH = np.empty((n_scratch, n_rows, N_OUTPUTS))
    SUMMARY = np.empty((n, N_SUMMARY))
    paths = [r.channels.path for r in runs]
    path_x = np.ascontiguousarray(np.concatenate([pa[:, 0] for pa in paths]))
    path_y = np.ascontiguousarray(np.concatenate([pa[:, 1] for pa in paths]))
    PATH_OFFSETS = np.zeros(n + 1, dtype=np.int64)
    PATH_OFFSETS[1:] = np.cumsum([pa.shape[0] for pa in paths])
    PATH_PARAMS = np.stack([np.asarray(driver_params(r.p), dtype=np.float64) for r in runs])
    PATH_STATE = np.zeros((n, 1))
    kernel = batch_parallel if parallel else batch_serial
    args = (
        P,
        TAB,
        X0,
        X,
        times,
        values,
        OFFSETS,
        HOLD,
        DRIVER,
        n_rows,
        dt,
        OUTPUT_SCALE,
        OUT,
        1 if traces else 0,
        SCRATCH,
        SUMMARY,
        path_x,
        path_y,
        PATH_OFFSETS,
        PATH_PARAMS,
        PATH_STATE,
    )
    if parallel and JIT_ENABLED:
        import numba

        # one job per grab: jobs differ in cost (modes, stops), static halves would leave cores idle
        old = numba.set_parallel_chunksize(1)
        try:
            kernel(*args)
        finally:
            numba.set_parallel_chunksize(old)
    else:
        kernel(*args)
    return [(SUMMARY[j].copy(), OUT[j] if traces else None) for j in range(n)]


def _group_key(run: PreparedRun) -> tuple[float, int]:
    return (run.dt, run.n_rows)


def run_jobs_here(
    jobs: Sequence[Job], traces: bool = False, parallel: bool = True, threads: int | None = None
) -> list[JobResult]:
    """Run jobs in this process: grouped by (dt, rows), each group one compiled
    batch (``prange`` over the jobs when ``parallel``). ``threads`` caps numba's
    threads for this call (1 inside pool workers, so cores are not oversubscribed)."""
    jobs = [as_job(j) for j in jobs]
    cache: dict = {}
    runs = [_prepare(j, cache) for j in jobs]
    groups: dict[tuple[float, int], list[int]] = {}
    for i, r in enumerate(runs):
        groups.setdefault(_group_key(r), []).append(i)
    results: list[JobResult | None] = [None] * len(jobs)
    old_threads = None
    if JIT_ENABLED and threads is not None and parallel:
        import numba

        old_threads = numba.get_num_threads()
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        for idx in groups.values():
            outs = _run_prepared([runs[i] for i in idx], traces, parallel and (threads is None or threads > 1))
            for i, (summ, trace) in zip(idx, outs, strict=True):
                r = runs[i]
                res = None
                if trace is not None:
                    res = Result(
                        trace,
                        r.scenario.name,
                        {"vehicle": r.vehicle.name, "variant": r.variant, "dt_s": r.dt, "scenario": r.scenario.source},
                    )
                results[i] = JobResult(jobs[i], dict(zip(SUMMARY_NAMES, summ.tolist(), strict=True)), res)
    finally:
        if old_threads is not None:
            import numba

            numba.set_num_threads(old_threads)
    return results  # type: ignore[return-value]


_WARM = [False]


def warm_up() -> None:
    """Compile (or load from the cache) the single-threaded batch kernel here,
    once per process, before starting local worker processes: with a cold cache
    every worker would otherwise compile the same code at once (N times the
    work on N cores); with a warm one this costs about 0.3 s."""
    if _WARM[0] or not JIT_ENABLED:
        return
    sc = load_scenario("reverse")
    run_jobs_here([Job(sc, dt=0.05)], traces=False, parallel=False)
    _WARM[0] = True


def _worker_chunk(jobs: list[Job], traces: bool, threads: int) -> list[JobResult]:
    """Task run in a pool process or a Dask worker (module level so it pickles)."""
    return run_jobs_here(jobs, traces=traces, parallel=threads > 1, threads=threads)


def _is_dask_client(obj: Any) -> bool:
    return type(obj).__name__ == "Client" and hasattr(obj, "get_executor") and hasattr(obj, "scheduler_info")


def _chunks(items: list, size: int) -> list[list]:
    return [items[i : i + size] for i in range(0, len(items), size)]


def simulate_many(
    jobs: Iterable[Any],
    executor: Any = None,
    *,
    traces: bool = True,
    chunk_size: int | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_result: Callable[[int, JobResult], None] | None = None,
) -> list[JobResult]:
    """Run many jobs; returns one :class:`JobResult` per job, in job order.

    ``jobs``: :class:`Job` objects, ``(scenario, vehicle[, overrides])`` tuples,
    mappings or bare scenarios. ``executor``:

    - ``None``: a process pool of ``workers`` processes (default: all cores),
      each running its chunks single-threaded;
    - ``"local"``: this process only, compiled batches with ``prange`` over all
      cores (no start-up cost; best for a few hundred short jobs);
    - any ``concurrent.futures.Executor`` (chunks are submitted to it);
    - a ``dask.distributed.Client`` (through its ``get_executor()``).

    ``traces=False`` keeps only the summaries (a 100 s run at 1 ms is 29 MB of
    trace). ``progress(done, total)`` is called as jobs complete, and
    ``on_result(index, job_result)`` for each job as it arrives (in completion
    order); it may write the trace away and set ``job_result.result = None`` so
    that a long sweep with traces never holds more than a few chunks of them.
    """
    job_list = [as_job(j) for j in jobs]
    total = len(job_list)
    if total == 0:
        return []
    if executor != "local":  # in this process, before anything is sent to a worker
        cache: dict = {}
        for job in job_list:
            check_job(job, cache)
    if executor == "local":
        # with traces, in slices, so that on_result can free them as it goes
        step = total if not (traces and on_result) else max(1, chunk_size or 16)
        out: list[JobResult] = []
        for start in range(0, total, step):
            part = run_jobs_here(job_list[start : start + step], traces=traces, parallel=True)
            for i, res in enumerate(part):
                if on_result:
                    on_result(start + i, res)
            out.extend(part)
            if progress:
                progress(len(out), total)
        return out
    if isinstance(executor, str):
        raise SingletrackError(
            f"executor = {executor!r}: allowed None, 'local', a concurrent.futures "
            "Executor or a dask.distributed Client"
        )
    own = None
    if executor is None or isinstance(executor, ProcessPoolExecutor):
        warm_up()
    if executor is None:
        n_workers = workers or os.cpu_count() or 1
        import multiprocessing

        # spawn: a fork of a process whose numba threads are running is not safe
        own = ProcessPoolExecutor(max_workers=n_workers, mp_context=multiprocessing.get_context("spawn"))
        pool: Executor = own
    elif _is_dask_client(executor):
        n_workers = workers or max(1, sum(w.get("nthreads", 1) for w in executor.scheduler_info()["workers"].values()))
        pool = executor.get_executor()
    elif isinstance(executor, Executor):
        n_workers = workers or getattr(executor, "_max_workers", None) or os.cpu_count() or 1
        pool = executor
    else:
        raise SingletrackError(
            f"executor = {executor!r}: allowed None, 'local', a concurrent.futures "
            "Executor or a dask.distributed Client"
        )
    if chunk_size is None:
        # a few chunks per worker: balances the load, keeps per-task overhead small
        chunk_size = max(1, math.ceil(total / (4 * n_workers)))
    indexed = list(enumerate(job_list))
    chunks = _chunks(indexed, chunk_size)
    results: list[JobResult | None] = [None] * total
    done = 0
    try:
        futures = {pool.submit(_worker_chunk, [j for _, j in ch], traces, 1): ch for ch in chunks}
        for fut in as_completed(futures):
            ch = futures[fut]
            for (i, _), res in zip(ch, fut.result(), strict=True):
                res.job = job_list[i]
                results[i] = res
                if on_result:
                    on_result(i, res)
            done += len(ch)
            if progress:
                progress(done, total)
    finally:
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
    return results  # type: ignore[return-value]


# --------------------------------------------------------------------------------------------
# Sweep files
# --------------------------------------------------------------------------------------------

SWEEP_KEYS = {"name", "scenario", "vehicle", "variant", "dt_s", "grid", "random", "traces"}
_SCHEMA_BY_PATH = {k.path: k for k in SCHEMA}


@dataclass
class Sweep:
    """A scenario plus parameter keys with values: ``points`` is the list of
    parameter dicts (file units), one per job."""

    name: str
    scenario: Any
    vehicle: Any
    variant: str | None
    dt: float | None
    keys: list[str]
    points: list[dict[str, float]]
    mode: str
    seed: int | None = None
    source: str = "<dict>"

    def jobs(self) -> list[Job]:
        return [
            Job(self.scenario, self.vehicle, dict(pt), self.variant, self.dt, tag=i) for i, pt in enumerate(self.points)
        ]


def _sweep_key(label: str, key: str) -> None:
    k = _SCHEMA_BY_PATH.get(key)
    if k is None or k.kind not in ("float", "int"):
        numeric = [p for p, s in _SCHEMA_BY_PATH.items() if s.kind in ("float", "int") and p != "schema_version"]
        raise ScenarioError(
            f"{label}: parameter key '{key}' is not a numeric vehicle parameter "
            f"(for example: {', '.join(numeric[:6])}, ...)"
        )


def _sweep_number(label: str, key: str, v: Any, param: str | None = None) -> float:
    """A finite number, within the vehicle schema's range of ``param`` if given."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{label}: {key} = {v!r}: must be a finite number")
    k = _SCHEMA_BY_PATH.get(param) if param else None
    if k is not None and k.lo is not None and not (k.lo <= v <= k.hi):
        raise ScenarioError(f"{label}: {key} = {v!r}: out of range, allowed [{k.lo:g}, {k.hi:g}] ({param})")
    return float(v)


def sweep_from_dict(data: Mapping[str, Any], label: str = "<dict>", base: Path | None = None) -> Sweep:
    """Check a sweep table and expand it to its list of parameter points."""
    for k in data:
        if k not in SWEEP_KEYS:
            raise ScenarioError(f"{label}: unknown key '{k}' (allowed: {', '.join(sorted(SWEEP_KEYS))})")
    if "scenario" not in data or not isinstance(data["scenario"], str):
        raise ScenarioError(f"{label}: scenario: required, a built-in scenario name or a path")
    scenario = data["scenario"]
    if base is not None and not Path(scenario).is_absolute() and (base / scenario).is_file():
        scenario = str(base / scenario)
    vehicle = data.get("vehicle")
    if vehicle is not None:
        if not isinstance(vehicle, str):
            raise ScenarioError(f"{label}: vehicle = {vehicle!r}: must be a built-in name or a path")
        if base is not None and not Path(vehicle).is_absolute() and (base / vehicle).is_file():
            vehicle = str(base / vehicle)
    variant = data.get("variant")
    if variant is not None and variant not in ("default", "thesis"):
        raise ScenarioError(f"{label}: variant = {variant!r}: allowed values are default, thesis")
    dt = None
    if "dt_s" in data:
        dt = check_dt(data["dt_s"], f"{label}: dt_s")
    has_grid = "grid" in data
    has_random = "random" in data
    if has_grid == has_random:
        raise ScenarioError(f"{label}: give exactly one of [grid] or [random]")
    name = check_name(label, "name", data["name"]) if "name" in data else "sweep"
    if "name" not in data and label != "<dict>" and name_problem(Path(label).stem) is None:
        name = Path(label).stem
    if has_grid:
        grid = data["grid"]
        if not isinstance(grid, Mapping) or not grid:
            raise ScenarioError(f"{label}: [grid] must be a table of 'section.key' = [values]")
        keys = list(grid)
        axes = []
        for key in keys:
            _sweep_key(label, key)
            vals = grid[key]
            if not isinstance(vals, list) or not vals:
                raise ScenarioError(f"{label}: grid.{key} = {vals!r}: must be a non-empty list of values")
            axes.append([_sweep_number(label, f"grid.{key}[{i}]", v, key) for i, v in enumerate(vals)])
        points = [dict(zip(keys, combo, strict=True)) for combo in product(*axes)]
        return Sweep(name, scenario, vehicle, variant, dt, keys, points, "grid", None, label)
    rnd = data["random"]
    if not isinstance(rnd, Mapping):
        raise ScenarioError(f"{label}: [random] must be a table")
    seed = rnd.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{label}: random.seed = {seed!r}: required, a non-negative integer")
    n = rnd.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 10_000_000:
        raise ScenarioError(f"{label}: random.n = {n!r}: required, an integer in [1, 10000000]")
    keys = [k for k in rnd if k not in ("seed", "n")]
    if not keys:
        raise ScenarioError(f"{label}: [random] needs at least one 'section.key' = {{low = .., high = ..}}")
    rng = np.random.default_rng(seed)
    columns: dict[str, np.ndarray] = {}
    for key in keys:
        _sweep_key(label, key)
        spec = rnd[key]
        if isinstance(spec, list):
            choices = [_sweep_number(label, f"random.{key}[{i}]", v, key) for i, v in enumerate(spec)]
            if not choices:
                raise ScenarioError(f"{label}: random.{key}: the list of choices must not be empty")
            columns[key] = np.asarray(choices)[rng.integers(0, len(choices), size=n)]
        elif isinstance(spec, Mapping) and set(spec) == {"low", "high"}:
            lo = _sweep_number(label, f"random.{key}.low", spec["low"], key)
            hi = _sweep_number(label, f"random.{key}.high", spec["high"], key)
            if not lo <= hi:
                raise ScenarioError(f"{label}: random.{key}: low = {lo:g} must not exceed high = {hi:g}")
            columns[key] = rng.uniform(lo, hi, size=n)
        else:
            raise ScenarioError(
                f"{label}: random.{key} = {spec!r}: must be {{low = .., high = ..}} "
                "(uniform) or a list of values to choose from"
            )
    points = [{k: float(columns[k][i]) for k in keys} for i in range(n)]
    return Sweep(name, scenario, vehicle, variant, dt, keys, points, "random", seed, label)


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep TOML file (paths inside it are relative to the file)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"sweep file '{path}': no such file")
    data = parse_toml(read_text(path, str(path), ScenarioError), str(path), ScenarioError)
    return sweep_from_dict(data, str(path), path.parent)


def sweep_table(sweep: Sweep, results: Sequence[JobResult]) -> dict[str, np.ndarray]:
    """Columns of the result table: job index, the parameter values, the summary."""
    cols: dict[str, np.ndarray] = {"job": np.arange(len(results), dtype=np.int64)}
    for k in sweep.keys:
        cols[k] = np.asarray([pt[k] for pt in sweep.points], dtype=np.float64)
    for name in SUMMARY_NAMES:
        cols[name] = np.asarray([r.summary[name] for r in results], dtype=np.float64)
    return cols


def run_sweep(
    sweep: Sweep,
    executor: Any = None,
    traces: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_result: Callable[[int, JobResult], None] | None = None,
) -> tuple[dict[str, np.ndarray], list[JobResult]]:
    """Run all jobs of a sweep; returns (table columns, job results)."""
    results = simulate_many(
        sweep.jobs(), executor, traces=traces, workers=workers, progress=progress, on_result=on_result
    )
    return sweep_table(sweep, results), results


def write_table(columns: Mapping[str, np.ndarray], path: str | Path) -> Path:
    """Write columns as Parquet (``.parquet``, needs pyarrow) or CSV (``.csv``, 17 digits)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise ScenarioError(f"--out {path}: the file must end in .parquet or .csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ScenarioError(
                f"--out {path}: writing Parquet needs pyarrow (pip install singletrack[dask]); or write a .csv file"
            ) from None
        with replaced_when_complete(path) as tmp:
            pq.write_table(pa.table({k: np.asarray(v) for k, v in columns.items()}), tmp)
        return path
    names = list(columns)
    n = len(next(iter(columns.values()))) if names else 0
    with replaced_when_complete(path) as tmp, open(tmp, "w", newline="\n") as f:
        f.write(",".join(names) + "\n")
        for i in range(n):
            f.write(",".join(_fmt(columns[k][i]) for k in names) + "\n")
    return path


def _fmt(v: Any) -> str:
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    return f"{float(v):.17g}"


def read_table(path: str | Path) -> dict[str, np.ndarray]:
    """Read back a table written by ``write_table``."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        t = pq.read_table(path)
        return {name: t.column(name).to_numpy() for name in t.column_names}
    with open(path) as f:
        names = f.readline().strip().split(",")
    data = np.genfromtxt(path, delimiter=",", skip_header=1, ndmin=2)
    return {n: (data[:, i].astype(np.int64) if n == "job" else data[:, i]) for i, n in enumerate(names)}


__all__ = [
    "simulate_many",
    "Job",
    "JobResult",
    "SUMMARY_NAMES",
    "run_jobs_here",
    "warm_up",
    "Sweep",
    "load_sweep",
    "sweep_from_dict",
    "run_sweep",
    "sweep_table",
    "write_table",
    "read_table",
    "ProgressBar",
]
