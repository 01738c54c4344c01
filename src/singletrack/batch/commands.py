"""``singletrack sweep SWEEP.toml [--workers N] [--scheduler tcp://HOST:8786] --out FILE``.

Runs a sweep file on a local Dask cluster (default), on a given Dask
scheduler, on a plain process pool or in this process, and writes one table
with a row per job (parameter values and summary metrics) as Parquet or CSV.
Every backend gives the same numbers, bit for bit: each job is computed alone.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

from ..argtypes import worker_count
from ..errors import SingletrackError

EXECUTORS = ("dask", "pool", "local")


class SweepError(SingletrackError):
    """A sweep command-line choice that cannot be used."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a parameter sweep (grid or seeded random sample) and write a table, a row per job",
        description="Run a sweep file: a scenario plus vehicle parameter keys with values, as a [grid] or a "
        "[random] sample with a seed. Writes one Parquet or CSV file with a row per job.",
    )
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--out", required=True, help="result table, .parquet or .csv")
    p.add_argument(
        "--workers",
        type=worker_count,
        default=None,
        help="worker processes of the local cluster or pool (default: all cores)",
    )
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument(
        "--executor",
        choices=EXECUTORS,
        default=None,
        help="dask (default: a local cluster, or --scheduler), pool (concurrent.futures process pool), "
        "local (this process, compiled batch over all cores)",
    )
    p.add_argument(
        "--traces",
        metavar="DIR",
        default=None,
        help="also write each job's full trace to DIR/job_NNNNN.(parquet|csv), "
        "as each job arrives (same format as --out)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


def _dask_client(scheduler: str | None, workers: int | None):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        return None, None
    if scheduler:
        return Client(scheduler, timeout="10s"), None
    cluster = LocalCluster(
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def close_dask(client, cluster) -> None:
    """Close the sweep's Dask client and local cluster once every result is in. A cluster whose
    worker processes stop late (a loaded machine: the nanny kills them after its own grace time,
    then the close times out) costs a warning, not the finished sweep."""
    try:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    except (TimeoutError, OSError) as exc:  # asyncio's TimeoutError is the builtin one
        why = f"{type(exc).__name__}: {str(exc) or 'no answer'}"
        msg = f"singletrack: the local Dask cluster did not stop cleanly ({why}); every job's result is in\n"
        sys.stderr.write(msg)


def cmd_sweep(args) -> int:
    from ..signals import OUTPUT_NAMES
    from ..simulation import compile_notice
    from . import ProgressBar, load_sweep, run_sweep, write_table

    out = Path(args.out)
    if out.suffix.lower() not in (".parquet", ".csv"):
        raise SweepError(f"--out {out}: the file must end in .parquet or .csv")
    sweep = load_sweep(args.sweep)
    executor_kind = args.executor or "dask"
    if args.scheduler and executor_kind != "dask":
        raise SweepError(f"--scheduler {args.scheduler}: only with --executor dask")
    if not args.quiet and not args.scheduler:  # a remote scheduler's workers compile there
        from .kernels import BATCH

        # the default model's kernel: what warm_up compiles, and what most sweeps run
        compile_notice([BATCH[executor_kind == "local"].kernel_name("wheels")], sys.stderr)
    client = cluster = None
    executor = None
    if executor_kind == "dask" and not args.scheduler:
        from . import warm_up

        warm_up()  # the local workers then load the kernel from the cache instead of compiling it each
    if executor_kind == "dask":
        if args.scheduler:
            try:
                import dask.distributed  # noqa: F401
            except ImportError:
                raise SweepError("--scheduler needs Dask: pip install singletrack[dask]") from None
        try:
            client, cluster = _dask_client(args.scheduler, args.workers)
        except OSError as exc:
            raise SweepError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
        if client is None:
            sys.stderr.write(
                "singletrack: Dask is not installed (pip install singletrack[dask]); using a process pool\n"
            )
            executor_kind = "pool"
        else:
            executor = client
    elif executor_kind == "local":
        executor = "local"
    where = {"dask": args.scheduler or "local Dask cluster", "pool": "process pool", "local": "this process"}
    if not args.quiet:
        sys.stderr.write(
            f"sweep {sweep.name}: {len(sweep.points)} jobs ({sweep.mode} over "
            f"{', '.join(sweep.keys)}) on {where[executor_kind]}\n"
        )
    progress = None if args.quiet else ProgressBar(sweep.name)
    suffix = out.suffix.lower()
    folder = Path(args.traces) if args.traces is not None else None
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)

    def write_trace(i, res):
        """Write a job's trace as soon as it arrives, then let it go."""
        name = folder / f"job_{i:05d}{suffix}"
        if suffix == ".csv":
            res.result.to_csv(name)
        else:
            write_table({n: res.result.data[:, j] for j, n in enumerate(OUTPUT_NAMES)}, name)
        res.result = None

    try:
        table, results = run_sweep(
            sweep,
            executor,
            traces=folder is not None,
            workers=args.workers,
            progress=progress,
            on_result=write_trace if folder is not None else None,
        )
        path = write_table(table, out)  # before the cluster stops: a late stop cannot cost the table
    finally:
        close_dask(client, cluster)
    print(f"wrote {path} ({len(results)} jobs)")
    if folder is not None:
        print(f"wrote {len(results)} traces to {folder}")
    return 0
