"""Running jobs: compiled batches in this process (``run_jobs_here``), chunks of jobs on a
process pool, any ``concurrent.futures`` executor or a Dask client (``simulate_many``)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np

from .. import _jit
from .._jit import JIT_ENABLED
from ..errors import SingletrackError
from ..model import model_name
from ..path_driver import driver_params
from ..results import Result
from ..scenario import load_scenario
from ..signals import N_OUTPUTS
from ..simulation import OUTPUT_SCALE, PreparedRun, check_run_size
from .jobs import Job, JobResult, as_job, check_job, prepare_job
from .kernels import BATCH, N_CHANNELS, N_SUMMARY, SUMMARY_NAMES


def _run_prepared(
    runs: Sequence[PreparedRun], traces: bool, parallel: bool
) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Run prepared jobs that share dt, n_rows and the model as one compiled batch."""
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
            n_scratch = _jit.get_num_threads()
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
    kernel = BATCH[bool(parallel)][model_name(runs[0].p)]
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
        (path_x, path_y, PATH_OFFSETS, PATH_PARAMS, PATH_STATE),
    )
    if parallel and JIT_ENABLED:
        # one job per grab: jobs differ in cost (modes, stops), static halves would leave cores idle
        old = _jit.set_parallel_chunksize(1)
        try:
            kernel(*args)
        finally:
            _jit.set_parallel_chunksize(old)
    else:
        kernel(*args)
    return [(SUMMARY[j].copy(), OUT[j] if traces else None) for j in range(n)]


def _group_key(run: PreparedRun) -> tuple[float, int, str]:
    return (run.dt, run.n_rows, model_name(run.p))


def run_jobs_here(
    jobs: Sequence[Job], traces: bool = False, parallel: bool = True, threads: int | None = None
) -> list[JobResult]:
    """Run jobs in this process: grouped by (dt, rows), each group one compiled
    batch (``prange`` over the jobs when ``parallel``). ``threads`` caps numba's
    threads for this call (1 inside pool workers, so cores are not oversubscribed)."""
    jobs = [as_job(j) for j in jobs]
    cache: dict = {}
    runs = [prepare_job(j, cache) for j in jobs]
    groups: dict[tuple[float, int, str], list[int]] = {}
    for i, r in enumerate(runs):
        groups.setdefault(_group_key(r), []).append(i)
    results: list[JobResult | None] = [None] * len(jobs)
    old_threads = None
    if JIT_ENABLED and threads is not None and parallel:
        old_threads = _jit.get_num_threads()
        _jit.set_num_threads(max(1, min(int(threads), _jit.max_threads())))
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
            _jit.set_num_threads(old_threads)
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

    ``workers`` and ``chunk_size`` (jobs per task; default a few chunks per
    worker) are whole numbers >= 1 or None. ``traces=False`` keeps only the
    summaries (a 100 s run at 1 ms is 29 MB of trace). ``progress(done, total)`` is called as jobs complete, and
    ``on_result(index, job_result)`` for each job as it arrives (in completion
    order); it may write the trace away and set ``job_result.result = None`` so
    that a long sweep with traces never holds more than a few chunks of them.
    """
    for name, value in (("chunk_size", chunk_size), ("workers", workers)):
        if value is not None and (
            isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 1
        ):
            raise SingletrackError(f"{name} = {value!r}: must be a whole number >= 1, or None (the default)")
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
