"""Many runs: compiled batches over vehicles, process pools, Dask, sweep files.

``simulate_many(jobs)`` runs many (scenario, vehicle) jobs. Jobs that share a
step and a number of rows are packed into one compiled batch whose outer loop
is a numba ``prange`` over the jobs, so one process uses all its cores without
pickling anything. Chunks of jobs go to any ``concurrent.futures`` executor
(a process pool by default) or a Dask client, for many cores or many machines.

Every job is computed alone, with exactly the code ``simulate()`` runs, so its
result does not depend on how the jobs were grouped or where they ran:
the same job gives bit-for-bit the same trace and summary everywhere.

Each job runs ``simulation.RUN_LOOP`` itself, the loop of ``simulate()``,
in chunks; every chunk is folded into a summary of the job
(``SUMMARY_NAMES``: peak lateral acceleration, stopping distance, final speed,
...) while still in cache, so a sweep of thousands of jobs needs no traces in
memory: one scratch trace per thread.

Sweep files (``load_sweep``) name a scenario and vehicle-parameter keys with
values, as a full grid or a seeded random sample; ``run_sweep`` turns one into
a table with a row per job, written as Parquet or CSV by ``write_table``.
"""

from __future__ import annotations

from ..progress import ProgressBar
from .jobs import Job, JobResult, as_job, check_job
from .kernels import SUMMARY_NAMES
from .run import run_jobs_here, simulate_many, warm_up
from .sweep import Sweep, load_sweep, run_sweep, sweep_from_dict, sweep_table
from .table import TableError, read_table, write_table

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
    "as_job",
    "check_job",
    "TableError",
]
