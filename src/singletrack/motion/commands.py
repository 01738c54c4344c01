"""``singletrack cue RUN.csv [--platform P.toml] [--vehicle V] --out DIR``.

Reads a run CSV (``singletrack run``) or a server log (``singletrack serve
--log``: CSV, or a Parquet folder when pyarrow is installed) by column names,
so this wing needs nothing from the realtime package. A log is cued segment by
segment (each init datagram restarts the drive, and the live cue with it).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import SingletrackError
from ..signals import OUTPUT_NAMES

LOG_MAGIC_PREFIX = "# singletrack realtime log"


class CueInputError(SingletrackError, ValueError):
    """A file ``cue`` cannot read."""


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


def read_drive(path: str | Path) -> tuple[dict, list[np.ndarray]]:
    """Meta (empty for a run CSV) and the output rows of each segment."""
    path = Path(path)
    if path.is_dir() or str(path).endswith(".parquet"):
        if not path.is_dir():
            raise CueInputError(f"log {str(path)!r}: no such folder")
        return _read_parquet(path)
    if not path.is_file():
        raise CueInputError(f"{str(path)!r}: no such file")
    return _read_csv(path)


def cue_drive(path, platform=None, vehicle=None, out="results", plot=True) -> list[Path]:
    """Cue a drive file and write ``<name>_cue.csv``, ``<name>_cue.json`` (and figures)."""
    from ..params import load_vehicle
    from .cue import CUE_COLUMNS, Cue, head_position
    from .perception import perception_figures

    meta, segments = read_drive(path)
    if not segments:
        raise CueInputError(f"{path}: no rows to cue")
    car = load_vehicle(vehicle if vehicle is not None else meta.get("vehicle"))
    first = segments[0]
    dt = float(meta["dt_s"]) if "dt_s" in meta else _step_of(first, path)
    cue = Cue(dt, platform, head_position(car), float(car.get("environment.gravity_mps2")))
    table = np.vstack([cue.run(rows) for rows in segments])
    name = Path(path).name.removesuffix(".parquet").removesuffix(".csv")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csv = out / f"{name}_cue.csv"
    header = ",".join(CUE_COLUMNS)
    np.savetxt(csv, table, delimiter=",", header=header, comments="", fmt="%.17g")
    summary = cue_summary(cue, table, perception_figures)
    summary.update({"source": str(path), "vehicle": car.name, "dt_s": dt, "rows": int(table.shape[0])})
    js = out / f"{name}_cue.json"
    js.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    paths = [csv, js]
    if plot:
        from .figures import plot_cue

        paths += plot_cue(table, summary, out, name)
    return paths


def _step_of(rows: np.ndarray, path) -> float:
    t = rows[:, OUTPUT_NAMES.index("time_s")]
    if t.size < 2:
        raise CueInputError(f"{path}: fewer than two rows, no step size")
    return round(float(np.median(np.diff(t))), 9)  # the run's dt, not its rounding in the time column


def cue_summary(cue, table: np.ndarray, figures) -> dict:
    """Leg limits, leg use, washout and perception figures of one cued drive."""
    from .cue import CUE_COLUMNS

    ix = {n: i for i, n in enumerate(CUE_COLUMNS)}
    legs = table[:, ix["leg1_m"] : ix["leg6_m"] + 1]
    pf = cue.platform
    w = cue.settings.washout
    return {
        "platform": pf.name,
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
    paths = cue_drive(args.file, platform=args.platform, vehicle=args.vehicle, out=args.out, plot=not args.no_plot)
    for p in paths:
        print(f"wrote {p}")
    summary = json.loads(paths[1].read_text(encoding="utf-8"))
    print(format_perception(summary))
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


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "cue", help="motion cue of a run CSV or server log: DIR/<name>_cue.csv, .json and figures (docs/motion.md)"
    )
    p.add_argument("file", help="run CSV (singletrack run) or server log (serve --log: CSV or .parquet folder)")
    p.add_argument("--platform", help="platform TOML file (default: the built-in generic hexapod)")
    p.add_argument("--vehicle", help="vehicle for the driver's head position (default: the log's, else bmw_e90_320i)")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--no-plot", action="store_true", help="no PNG figures")
    p.set_defaults(func=cmd_cue)
