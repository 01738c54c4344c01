"""Reading the drives the cue works on: a run CSV (``singletrack run``) or a server log
(``singletrack serve --log``: CSV, or a Parquet folder when pyarrow is installed), by column
names, so the motion wing needs nothing from the realtime package. Shared by ``cue`` and the
platform fit (``tune.py``)."""

from __future__ import annotations

import json
import math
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


def _step_of(rows: np.ndarray, path) -> float:
    t = rows[:, OUTPUT_NAMES.index("time_s")]
    if t.size < 2:
        raise CueInputError(f"{path}: fewer than two rows, no step size")
    step = float(np.median(np.diff(t)))
    return round(step, 9) if math.isfinite(step) else step  # the run's dt, not its rounding in the time column
