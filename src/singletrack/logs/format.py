"""The log format of measured drives (docs/reference/logs.md): a CSV or Parquet table with
``time_s`` first, then any of the model's input and output names in the units of
docs/reference/inputs-outputs.md, plus the few measured signals the model has no name for.

A ``singletrack run`` CSV is a valid log, and so is one joined with its scenario's inputs, so
a fit can compare a simulated drive with a measured one column by column. Sampling may be
non-uniform; NaN marks a sample that is missing.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SingletrackError
from ..signals import INPUTS, OUTPUTS
from ..units import unit_of

#: Measured signals that are neither a model input nor a model output: name -> (unit, meaning).
EXTRA_COLUMNS: dict[str, tuple[str, str]] = {
    "steering_wheel_angle_deg": ("deg", "measured hand-wheel angle, + = counter-clockwise (left)"),
    "road_grade_pct": ("%", "road grade, + = uphill"),
    "road_bank_deg": ("deg", "road bank (cross slope), + = right side down"),
    "wheel_speed_front_mps": (
        "m/s",
        "front wheels' circumferential speed (mean of left and right), as the ABS reports it",
    ),
    "wheel_speed_rear_mps": (
        "m/s",
        "rear wheels' circumferential speed (mean of left and right), as the ABS reports it",
    ),
    "brake_pressed": ("–", "brake light switch, 0 / 1"),
}

_INPUT_BY_NAME = {s.name: s for s in INPUTS}


def _unit_of(name: str) -> str:
    if name in EXTRA_COLUMNS:
        return EXTRA_COLUMNS[name][0]
    if name in _INPUT_BY_NAME:
        unit = _INPUT_BY_NAME[name].unit
        return "–" if unit == "1" else unit
    return unit_of(name)


#: Every column a log may hold, in the order of the docs: time, inputs, outputs, extras.
COLUMNS: tuple[str, ...] = (
    ("time_s",) + tuple(s.name for s in INPUTS) + tuple(s.name for s in OUTPUTS[1:]) + tuple(EXTRA_COLUMNS)
)
#: Column -> the unit its values are in.
UNITS: dict[str, str] = {name: _unit_of(name) for name in COLUMNS}


class LogError(SingletrackError, ValueError):
    """A log file, or a folder to import one from, that cannot be used."""


@dataclass
class LogTable:
    """A measured drive: ``data`` has one row per sample and one column per name in
    ``columns`` (``time_s`` first); ``meta`` says where it came from."""

    columns: list[str]
    data: np.ndarray
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.data.shape[0])

    def column(self, name: str) -> np.ndarray:
        """One column's values (a view); a LogError naming the columns there when absent."""
        if name not in self.columns:
            raise LogError(f"log has no column {name!r} (it has: {', '.join(self.columns)})")
        return self.data[:, self.columns.index(name)]


def check_log(table: LogTable, source: str = "log") -> LogTable:
    """``table`` if it is a valid log, else a one-line LogError naming ``source``, the column
    and the row (row 1 is the first data row)."""
    cols = list(table.columns)
    if not cols or cols[0] != "time_s":
        first = cols[0] if cols else "nothing"
        raise LogError(f"{source}: the first column must be 'time_s', not {first!r}")
    seen: set[str] = set()
    for name in cols:
        if name in seen:
            raise LogError(f"{source}: column {name!r} appears twice")
        seen.add(name)
        if name not in UNITS:
            raise LogError(
                f"{source}: unknown column {name!r}: allowed are the model's input and output names "
                f"and {', '.join(EXTRA_COLUMNS)} (docs/reference/logs.md)"
            )
    data = np.asarray(table.data, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != len(cols):
        raise LogError(f"{source}: {data.shape} values for {len(cols)} columns")
    if data.shape[0] < 2:
        raise LogError(f"{source}: {data.shape[0]} rows; a log needs at least 2")
    t = data[:, 0]
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise LogError(
            f"{source}: column 'time_s' row {bad[0] + 1}: {float(t[bad[0]])!r}; time must be a finite number"
        )
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        k = step[0]
        raise LogError(
            f"{source}: column 'time_s' row {k + 2}: {float(t[k + 1])!r} after {float(t[k])!r}; time must increase"
        )
    for j, name in enumerate(cols[1:], start=1):
        col = data[:, j]
        inf = np.flatnonzero(np.isinf(col))
        if inf.size:
            raise LogError(
                f"{source}: column {name!r} row {inf[0] + 1}: {float(col[inf[0]])!r}; use NaN for a missing sample"
            )
        signal = _INPUT_BY_NAME.get(name)
        if signal is not None:
            ok = np.isnan(col) | ((col >= signal.lo) & (col <= signal.hi))
            if signal.zero_is_vehicle_value:
                ok |= col == 0
            out = np.flatnonzero(~ok)
            if out.size:
                k = out[0]
                raise LogError(f"{source}: column {name!r} row {k + 1}: {float(col[k])!r} outside {signal.range_text}")
    table.data = data
    return table


def read_log(path: str | Path) -> LogTable:
    """The log in ``path`` (``.parquet`` by its suffix, else CSV), checked by :func:`check_log`."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such log file")
    if path.suffix.lower() == ".parquet":
        return check_log(_read_parquet(path), str(path))
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError:
        raise LogError(f"{path}: not a text CSV file") from None
    if not rows:
        raise LogError(f"{path}: empty file; a log starts with a header line 'time_s,...'")
    cols = [c.strip() for c in rows[0]]
    body = [r for r in rows[1:] if r]
    data = np.empty((len(body), len(cols)))
    for i, row in enumerate(body):
        if len(row) != len(cols):
            raise LogError(f"{path}: row {i + 1} has {len(row)} values for {len(cols)} columns")
        for j, text in enumerate(row):
            text = text.strip()
            try:
                data[i, j] = math.nan if text == "" else float(text)
            except ValueError:
                raise LogError(
                    f"{path}: column {cols[j]!r} row {i + 1}: {text!r} is not a number (NaN or empty = missing)"
                ) from None
    return check_log(LogTable(cols, data), str(path))


def _read_parquet(path: Path) -> LogTable:
    from ..results import open_parquet

    table, meta = open_parquet(path, LogError)
    columns = []
    for name in table.column_names:
        try:
            columns.append(np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=np.float64))
        except (TypeError, ValueError):
            raise LogError(f"{path}: column {name!r} is {table.schema.field(name).type}, not numbers") from None
    data = np.column_stack(columns) if columns else np.empty((table.num_rows, 0))
    return LogTable(list(table.column_names), data, meta)


def write_log(path: str | Path, table: LogTable, decimals: dict[str, int] | None = None) -> Path:
    """Write ``table`` (checked first) as Parquet for a ``.parquet`` path, else CSV; written
    whole or not at all. ``decimals`` rounds the named columns (a measured signal carries no
    more digits than its sensor)."""
    from ..results import write_table

    path = Path(path)
    check_log(table, str(path))
    data = table.data
    if decimals:
        data = data.copy()
        for name, d in decimals.items():
            if name in table.columns:
                j = table.columns.index(name)
                data[:, j] = np.round(data[:, j], d)
    fmt = "parquet" if path.suffix.lower() == ".parquet" else "csv"
    return write_table(path, data, table.columns, fmt=fmt, meta=table.meta)
