"""``singletrack cue RUN.csv [--platform P.toml] [--vehicle V] --out DIR``.

Reads a run CSV (``singletrack run``) or a server log (``singletrack serve
--log``: CSV, or a Parquet folder when pyarrow is installed) by column names,
so this wing needs nothing from the realtime package. A log is cued segment by
segment (each init datagram restarts the drive, and the live cue with it).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import SingletrackError
from ..signals import OUTPUT_NAMES

LOG_MAGIC_PREFIX = "# singletrack realtime log"


class CueInputError(SingletrackError, ValueError):
    """A file ``cue`` cannot read."""


class CueOptionError(SingletrackError, ValueError):
    """A cueing option of ``cue``, ``serve`` or ``drive`` that cannot be used."""


#: ``--cueing`` choices: the classical washout and the optimal cueing (``mpc.py``).
CUEING_METHODS = ("classical", "mpc")


def check_cueing(cueing: str | None) -> None:
    """A one-line CueOptionError for a ``--cueing`` other than classical or mpc (``None`` is classical)."""
    if cueing is None or cueing in CUEING_METHODS:
        return
    raise CueOptionError(f"--cueing {cueing!r}: allowed values are {', '.join(CUEING_METHODS)}")


def motion_platform(motion: str | None, platform: str | None) -> str | None:
    """The cue's platform for ``serve``/``drive`` from ``--motion [FILE]`` and ``--platform
    FILE``: ``None`` for no cue, '' for the built-in, else the file. ``--platform`` without
    ``--motion``, or two different files, is a one-line CueOptionError (never silently ignored)."""
    if platform is None:
        return motion
    if motion is None:
        raise CueOptionError(f"--platform {platform}: needs --motion (the platform is the motion cue's)")
    if motion and motion != platform:
        raise CueOptionError(f"--motion {motion} and --platform {platform}: two different platforms, give one")
    return platform


def _outputs_by_name(header: list[str], data: np.ndarray, label: str) -> np.ndarray:
    ix = {n: i for i, n in enumerate(header)}
    missing = [n for n in OUTPUT_NAMES if n not in ix]
    if missing:
        raise CueInputError(f"{label}: no column {missing[0]!r}: not a singletrack run CSV or server log")
    return np.ascontiguousarray(data[:, [ix[n] for n in OUTPUT_NAMES]])


def _read_csv(path: Path) -> tuple[dict, list[np.ndarray]]:
    """(meta, output rows per segment): '# meta' and '# x0' lines of a log, or a plain run CSV."""
    lines = path.read_text(encoding="utf-8").split("\n")
    torn = lines[-1] != ""
    lines = lines[:-1]
    meta: dict = {}
    header: list[str] | None = None
    segments: list[list[str]] = [[]]
    for i, line in enumerate(lines):
        if line.startswith("# meta "):
            meta = json.loads(line[7:])
        elif line.startswith("# x0 "):
            if segments[-1]:
                segments.append([])
        elif line.startswith("#"):
            continue
        elif header is None:
            header = line.split(",")
        elif line.count(",") == len(header) - 1:
            segments[-1].append(line)
        elif not (torn or i == len(lines) - 1):
            raise CueInputError(f"{path}:{i + 1}: {line.count(',') + 1} fields, expected {len(header)}")
    if header is None:
        raise CueInputError(f"{path}: no column header")
    out = []
    for rows in segments:
        if rows:
            data = np.loadtxt(rows, delimiter=",", ndmin=2)
            out.append(_outputs_by_name(header, data, str(path)))
    return meta, out


def _read_parquet(path: Path) -> tuple[dict, list[np.ndarray]]:
    import pyarrow.parquet as pq

    parts = sorted(path.glob("part-*.parquet"))
    if not parts:
        raise CueInputError(f"{path}: no part-*.parquet files")
    meta: dict = {}
    starts: set[int] = set()
    chunks = []
    for part in parts:
        table = pq.read_table(part)
        md = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
        meta = meta or json.loads(md.get("singletrack_meta", "{}"))
        starts.update(int(row) for row, _x0 in json.loads(md.get("singletrack_x0_events", "[]")))
        cols = table.column_names
        data = np.column_stack([np.asarray(table.column(n).to_numpy(), dtype=np.float64) for n in cols])
        if data.size:
            chunks.append(_outputs_by_name(cols, data, str(path)))
    data = np.vstack(chunks) if chunks else np.empty((0, len(OUTPUT_NAMES)))
    bounds = sorted(starts | {0}) + [data.shape[0]]
    return meta, [data[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


def _read_parquet_file(path: Path) -> tuple[dict, list[np.ndarray]]:
    """A run table written by ``run --format parquet``: one segment, meta from its schema
    (less ``vehicle``: a run's meta names the car for people, ``--vehicle`` chooses it, as
    for a run CSV)."""
    from ..results import read_parquet_table

    cols, data, meta = read_parquet_table(path)
    meta.pop("vehicle", None)
    return meta, [_outputs_by_name(cols, data, str(path))] if data.size else []


def read_drive(path: str | Path) -> tuple[dict, list[np.ndarray]]:
    """Meta (empty for a run CSV) and the output rows of each segment."""
    path = Path(path)
    if path.is_dir() or str(path).endswith(".parquet"):
        if path.is_file():
            return _read_parquet_file(path)
        if not path.is_dir():
            raise CueInputError(f"log {str(path)!r}: no such folder")
        return _read_parquet(path)
    if not path.is_file():
        raise CueInputError(f"{str(path)!r}: no such file")
    return _read_csv(path)


def _meta_number(meta: dict, key: str, path) -> float | None:
    if key not in meta:
        return None
    v = meta[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CueInputError(f"{path}: meta {key} = {v!r}: must be a finite number")
    return float(v)


def row_step(meta: dict, segments: list[np.ndarray], path) -> float:
    """The time between two rows [s]: the meta's ``dt_s`` times its ``every`` (rows kept per
    model step), else the median step of the time column; checked against the cue's range
    and against every segment's time column, which must rise by that step (within 1 %)."""
    from .cue import check_dt

    dt = _meta_number(meta, "dt_s", path)
    every = _meta_number(meta, "every", path)
    if every is not None and not (every >= 1 and every == int(every)):
        raise CueInputError(f"{path}: meta every = {meta['every']!r}: must be a whole number >= 1")
    step = dt * (every or 1.0) if dt is not None else _step_of(segments[0], path)
    check_dt(step, str(path))
    first = 1
    for rows in segments:
        t = rows[:, OUTPUT_NAMES.index("time_s")]
        d = np.diff(t)
        with np.errstate(invalid="ignore"):
            bad = ~(np.abs(d - step) <= 0.01 * step)
        if bad.any():
            k = int(np.argmax(bad))
            raise CueInputError(
                f"{path}: time_s goes from {float(t[k])!r} to {float(t[k + 1])!r} at row {first + k + 1}: "
                f"the rows must be {step:g} s apart (the {'meta dt_s' if dt is not None else 'median step'})"
            )
        first += rows.shape[0]
    return step


def cue_drive(
    path,
    platform=None,
    vehicle=None,
    out="results",
    plot=True,
    fmt="csv",
    every=1,
    precision="full",
    cueing=None,
) -> list[Path]:
    """Cue a drive file and write ``<name>_cue.csv`` (or ``.parquet``), ``<name>_cue.json``
    (and figures), each to a temporary name renamed when complete. The input is checked
    first (``check_rows``, ``row_step``); ``every`` keeps every N-th cue row in the table
    (the cue itself, the summary and the figures use every row). ``cueing`` None is the
    log's ``motion_cueing`` (a server log of ``serve --motion --cueing``), else classical."""
    from ..files import replaced_when_complete
    from ..params import load_vehicle
    from ..results import check_output_choice, require_pyarrow, write_table
    from .cue import CUE_COLUMNS, CUE_DECIMALS_BY_NAME, Cue, check_rows, head_position
    from .mpc import MpcCue
    from .perception import perception_figures

    check_output_choice(fmt, precision, every)
    if fmt == "parquet":
        require_pyarrow(Path(out))
    meta, segments = read_drive(path)
    if not segments:
        raise CueInputError(f"{path}: no rows to cue")
    first = 1
    for rows in segments:
        check_rows(rows, str(path), first)
        first += rows.shape[0]
    dt = row_step(meta, segments, path)
    if cueing is None:
        cueing = meta.get("motion_cueing", "classical")
        if cueing not in CUEING_METHODS:
            raise CueInputError(
                f"{path}: meta motion_cueing = {cueing!r}: allowed values are {', '.join(CUEING_METHODS)}"
            )
    car = load_vehicle(vehicle if vehicle is not None else meta.get("vehicle"))
    cue: Cue | MpcCue
    if cueing == "mpc":
        cue = MpcCue(dt, platform, head_position(car), float(car.get("environment.gravity_mps2")))
    else:
        cue = Cue(dt, platform, head_position(car), float(car.get("environment.gravity_mps2")))
    table = np.vstack([cue.run(rows) for rows in segments])
    name = Path(path).name.removesuffix(".parquet").removesuffix(".csv")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = cue_summary(cue, table, perception_figures)
    kept = table[::every]
    summary.update(
        {
            "source": str(path),
            "vehicle": car.name,
            "dt_s": dt,
            "rows": int(table.shape[0]),
            "every": every,
            "rows_written": int(kept.shape[0]),
            "format": fmt,
            "precision": precision,
        }
    )
    table_path = write_table(
        out / f"{name}_cue.{fmt}",
        kept,
        CUE_COLUMNS,
        fmt=fmt,
        precision=precision,
        meta={k: summary[k] for k in ("source", "vehicle", "dt_s", "rows", "every", "precision")},
        decimals=CUE_DECIMALS_BY_NAME,
    )
    js = out / f"{name}_cue.json"
    with replaced_when_complete(js) as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    paths = [table_path, js]
    if plot:
        from .figures import plot_cue

        paths += plot_cue(table, summary, out, name)
    return paths


def _step_of(rows: np.ndarray, path) -> float:
    t = rows[:, OUTPUT_NAMES.index("time_s")]
    if t.size < 2:
        raise CueInputError(f"{path}: fewer than two rows, no step size")
    step = float(np.median(np.diff(t)))
    return round(step, 9) if math.isfinite(step) else step  # the run's dt, not its rounding in the time column


def cue_summary(cue, table: np.ndarray, figures) -> dict:
    """Leg limits, leg use, washout and perception figures of one cued drive."""
    from .cue import CUE_COLUMNS

    ix = {n: i for i, n in enumerate(CUE_COLUMNS)}
    legs = table[:, ix["leg1_m"] : ix["leg6_m"] + 1]
    from .washout import washout_tables

    pf = cue.platform
    w = cue.washout
    extra = cue.summary() if hasattr(cue, "summary") else {}
    return {
        "platform": pf.name,
        "platform_file": pf.path,
        "platform_tables": {**washout_tables(w), "limiter": {"knee": pf.knee}},
        "cueing": getattr(cue, "cueing", "classical"),
        **extra,
        "leg_min_m": pf.leg_min_m,
        "leg_max_m": pf.leg_max_m,
        "leg_neutral_m": [float(x) for x in pf.neutral_legs()],
        "legs_min_m": [float(x) for x in legs.min(axis=0)],
        "legs_max_m": [float(x) for x in legs.max(axis=0)],
        "legs_inside_stroke": bool((legs > pf.leg_min_m).all() and (legs < pf.leg_max_m).all()),
        "limiter_active_share": float(np.mean(table[:, ix["limiter_scale"]] < 1.0)),
        "surge_final_m": float(table[-1, ix["surge_m"]]),
        "surge_max_abs_m": float(np.abs(table[:, ix["surge_m"]]).max()),
        "perception": figures(table, CUE_COLUMNS, w.tilt_rate_limit_dps, cue.settings.perception),
        "washout": asdict(w),
        "perception_model": asdict(cue.settings.perception),
    }


def cmd_cue(args) -> int:
    check_cueing(args.cueing)
    if args.fit_platform is not None:
        return _cmd_fit(args)
    if args.stroke_share is not None:
        raise CueOptionError("--stroke-share: needs --fit-platform OUT.toml")
    if len(args.file) != 1:
        raise CueOptionError(
            f"cue: {len(args.file)} files given: give one run CSV or log (or --fit-platform OUT.toml and any drives)"
        )
    paths = cue_drive(
        args.file[0],
        platform=args.platform,
        vehicle=args.vehicle,
        out=args.out,
        plot=not args.no_plot,
        fmt=args.fmt,
        every=args.every,
        precision=args.precision,
        cueing=args.cueing,
    )
    for p in paths:
        print(f"wrote {p}")
    summary = json.loads(paths[1].read_text(encoding="utf-8"))
    print(format_perception(summary))
    return 0


def _cmd_fit(args) -> int:
    from .tune import fit_platform

    share = 0.9 if args.stroke_share is None else args.stroke_share
    path, fit = fit_platform(args.fit_platform, args.file, args.platform, args.vehicle, share)
    print(f"wrote {path}")
    capped = " (capped at the largest gain a file allows)" if fit.capped else ""
    print(
        f"gains x{fit.factor:.4g}{capped}: largest stroke share {fit.share:.4f} (asked <= {fit.target:g}) "
        f"on {len(fit.drives)} drives: {', '.join(fit.drives)}"
    )
    return 0


def format_perception(summary: dict) -> str:
    lines = ["axis    RMS perceived error   no motion"]
    for axis, e in summary["perception"]["axes"].items():
        lines.append(f"{axis:6s}  {e['rms_error']:10.4f}   {e['rms_error_no_motion']:10.4f}  {e['unit']}")
    p = summary["perception"]
    lines.append(
        f"tilt rate max {p['tilt_rate_max_dps']:.4f} deg/s (limit {p['tilt_rate_limit_dps']:g}), "
        f"legs inside stroke: {summary['legs_inside_stroke']}"
    )
    return "\n".join(lines)


def add_cueing_option(p) -> None:
    """``--cueing``, shared by ``cue``, ``serve`` and ``drive``."""
    p.add_argument(
        "--cueing",
        choices=CUEING_METHODS,
        help="motion cueing algorithm (default classical: the washout; mpc: the optimal cueing, docs/motion.md)",
    )


def register(subparsers) -> None:
    from ..results import add_output_options

    p = subparsers.add_parser(
        "cue", help="motion cue of a run CSV or server log: DIR/<name>_cue.csv, .json and figures (docs/motion.md)"
    )
    p.add_argument(
        "file",
        nargs="*",
        help="run CSV (singletrack run) or server log (serve --log: CSV or .parquet folder); with --fit-platform "
        "the reference drives: any of those, built-in scenario names or scenario TOML files (default: every "
        "built-in scenario)",
    )
    p.add_argument(
        "--fit-platform",
        metavar="OUT",
        help="scale the washout gains of --platform so the reference drives use at most --stroke-share of the "
        "stroke, and write the tuned platform file OUT (docs/motion.md#fitting-the-gains)",
    )
    p.add_argument(
        "--stroke-share",
        type=float,
        metavar="S",
        help="with --fit-platform: the largest share of each leg's stroke (from neutral) to use (default 0.9)",
    )
    p.add_argument(
        "--platform",
        metavar="FILE",
        help="platform TOML file: geometry and the cue's tuning (default: the built-in generic hexapod)",
    )
    add_cueing_option(p)
    p.add_argument("--vehicle", help="vehicle for the driver's head position (default: the log's, else bmw_e90_320i)")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--no-plot", action="store_true", help="no PNG figures")
    add_output_options(p, "the cue table DIR/<name>_cue.csv or .parquet")
    p.set_defaults(func=cmd_cue)
