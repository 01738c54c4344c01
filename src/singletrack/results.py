"""The result table: one row per step, the docs/reference/inputs-outputs.md#outputs columns (edge units as named)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .errors import SingletrackError
from .files import replaced_when_complete
from .signals import OUTPUT_NAMES


class OutputError(SingletrackError, ValueError):
    """An output format, precision or row step that cannot be used, or a Parquet file that
    cannot be written or read."""


class Result:
    """A light column table. ``result["vx_mps"]`` is a numpy array, ``len()``
    the number of rows; ``to_csv`` writes it, ``to_pandas`` converts it."""

    def __init__(self, data: np.ndarray, name: str = "run", meta: dict | None = None):
        if data.ndim != 2 or data.shape[1] != len(OUTPUT_NAMES):
            raise ValueError(f"result data must have {len(OUTPUT_NAMES)} columns, got shape {data.shape}")
        self.data = data
        self.name = name
        self.meta = dict(meta or {})
        self._index = {n: i for i, n in enumerate(OUTPUT_NAMES)}

    columns = OUTPUT_NAMES

    def __len__(self) -> int:
        return self.data.shape[0]

    def __getitem__(self, column: str) -> np.ndarray:
        try:
            return self.data[:, self._index[column]]
        except KeyError:
            raise KeyError(f"no column {column!r}; columns are {', '.join(OUTPUT_NAMES)}") from None

    def __contains__(self, column: str) -> bool:
        return column in self._index

    def row(self, k: int) -> dict[str, float]:
        return {n: float(v) for n, v in zip(OUTPUT_NAMES, self.data[k], strict=True)}

    def to_csv(self, path: str | Path, precision: str = "full") -> Path:
        """Write the table: each number in the shortest form that reads back to the same float
        (``precision="signal"``: rounded per column, see ``signal_decimals``)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_table(path, self.data, precision=precision)

    def to_parquet(self, path: str | Path, precision: str = "full") -> Path:
        """Write the table as one Parquet file (needs pyarrow); ``meta`` (with ``every`` and
        ``precision``) goes in its schema as JSON."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {**self.meta, "every": int(self.meta.get("every", 1)), "precision": precision}
        return write_table(path, self.data, fmt="parquet", precision=precision, meta=meta)

    def to_csv_in(self, folder: str | Path) -> Path:
        """Write ``folder/<name>.csv`` (the name checked: never a path outside ``folder``)."""
        return self.write_in(folder)

    def write_in(self, folder: str | Path, fmt: str = "csv", precision: str = "full") -> Path:
        """Write ``folder/<name>.csv`` or ``.parquet`` (the name checked: never a path outside ``folder``)."""
        from .names import output_path

        check_output_choice(fmt, precision, 1)
        path = output_path(folder, self.name, f".{fmt}")
        return self.to_parquet(path, precision) if fmt == "parquet" else self.to_csv(path, precision)

    def every(self, n: int) -> Result:
        """Rows 0, n, 2n, ... (``meta["every"]`` multiplied by n, so it counts model steps per row)."""
        check_every(n)
        meta = dict(self.meta)
        meta["every"] = int(meta.get("every", 1)) * n
        return Result(np.ascontiguousarray(self.data[::n]), self.name, meta)

    def to_pandas(self):
        import pandas as pd  # optional dependency

        return pd.DataFrame(self.data, columns=list(OUTPUT_NAMES))

    @classmethod
    def from_csv(cls, path: str | Path) -> Result:
        path = Path(path)
        with path.open() as f:
            header = f.readline().strip().split(",")
        if tuple(header) != OUTPUT_NAMES:
            raise ValueError(f"{path}: header does not match the singletrack output columns")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        return cls(data, path.stem)

    @classmethod
    def from_parquet(cls, path: str | Path) -> Result:
        """A table written by ``to_parquet`` (or ``run --format parquet``), its meta included."""
        path = Path(path)
        columns, data, meta = read_parquet_table(path)
        if tuple(columns) != OUTPUT_NAMES:
            raise OutputError(f"{path}: columns do not match the singletrack output columns")
        return cls(data, path.stem, meta)


_ROWS_PER_BLOCK = 4096

#: Output formats of ``run`` and ``cue`` (``--format``) and CSV precisions (``--precision``).
FORMATS = ("csv", "parquet")
PRECISIONS = ("full", "signal")

#: ``--precision signal``: decimals kept per column, by the unit at the end of its name (the
#: longest match wins); a column named in ``SIGNAL_DECIMALS_BY_NAME`` has its own. Each keeps
#: the signal's resolution with room to spare (docs/api.md#output-files). A column with
#: neither (gear, clutch state, flags) is a whole number and written in full.
SIGNAL_DECIMALS_BY_UNIT = {
    "_s": 6,
    "_deg": 4,
    "_dps": 4,
    "_dps2": 3,
    "_mps": 4,
    "_mps2": 4,
    "_rpm": 2,
    "_nm": 3,
    "_n": 1,
    "_m": 4,
}
SIGNAL_DECIMALS_BY_NAME = {"slip_ratio_front": 5, "slip_ratio_rear": 5}


def signal_decimals(columns, by_name: dict[str, int] | None = None) -> list[int | None]:
    """Decimals ``--precision signal`` keeps for each column (None: written in full)."""
    names = {**SIGNAL_DECIMALS_BY_NAME, **(by_name or {})}
    units = sorted(SIGNAL_DECIMALS_BY_UNIT, key=len, reverse=True)
    out: list[int | None] = []
    for c in columns:
        if c in names:
            out.append(names[c])
        else:
            out.append(next((SIGNAL_DECIMALS_BY_UNIT[u] for u in units if c.endswith(u)), None))
    return out


def rounded(data: np.ndarray, decimals: list[int | None]) -> np.ndarray:
    """A copy of ``data`` with column j rounded to ``decimals[j]`` (a value too large to
    round in a float, |x| 10^d >= 2^52, is left as it is)."""
    out = np.array(data, dtype=np.float64, copy=True)
    for j, d in enumerate(decimals):
        if d is not None:
            col = out[:, j]
            small = np.abs(col) < 2.0**52 / 10.0**d
            out[:, j] = np.where(small, np.round(col, d), col)
    return out


def format_rows(data: np.ndarray) -> str:
    """CSV lines for ``data``: Python's shortest round-trip ``repr`` of each float, without a
    trailing ``.0`` (``3`` not ``3.0``) and without negative zero, so ``float(text)`` gives the
    value back bit for bit (-0.0 reads back as 0.0, which compares equal)."""
    clean = data + 0.0  # -0.0 + 0.0 is +0.0 in round-to-nearest
    text = "\n".join(",".join(map(repr, row)) for row in clean.tolist()) + "\n"
    # repr writes no other ".0" before a comma or a line's end (no trailing zeros; "1e+16" for
    # big whole numbers); plain replaces take a quarter less of the write's time than a regex
    return text.replace(".0,", ",").replace(".0\n", "\n")


def check_output_choice(fmt: str, precision: str, every: int) -> None:
    """One-line errors for a format, precision or row step that ``write_table`` cannot use."""
    if fmt not in FORMATS:
        raise OutputError(f"--format {fmt!r}: allowed {', '.join(FORMATS)}")
    if precision not in PRECISIONS:
        raise OutputError(f"--precision {precision!r}: allowed {', '.join(PRECISIONS)}")
    check_every(every)


def check_every(every: int) -> None:
    """A one-line OutputError unless ``every`` is a whole number >= 1."""
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise OutputError(f"--every {every!r}: must be a whole number >= 1 (keep every N-th row)")


def write_table(
    path: str | Path,
    data: np.ndarray,
    columns=OUTPUT_NAMES,
    *,
    fmt: str = "csv",
    precision: str = "full",
    meta: dict | None = None,
    decimals: dict[str, int] | None = None,
) -> Path:
    """Write a table (rows x ``columns``) as CSV or Parquet: to a hidden temporary name
    beside ``path``, renamed onto it when complete, so a full disk or a kill never leaves a
    cut file and a symlink at ``path`` is replaced, never written through. ``precision``
    "full" writes every float so that it reads back bit for bit; "signal" rounds each
    column to ``signal_decimals`` (``decimals`` overrides by name). Parquet (pyarrow,
    imported only here) carries ``meta`` as JSON in the schema's ``singletrack_meta``."""
    path = Path(path)
    check_output_choice(fmt, precision, 1)
    if precision == "signal":
        data = rounded(data, signal_decimals(columns, decimals))
    if fmt == "parquet":
        require_pyarrow(path)
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({c: np.ascontiguousarray(data[:, j]) for j, c in enumerate(columns)})
        table = table.replace_schema_metadata({"singletrack_meta": json.dumps(meta or {})})
        with replaced_when_complete(path) as tmp:
            pq.write_table(table, tmp, compression="zstd")
        return path
    with replaced_when_complete(path) as tmp, open(tmp, "w", newline="\n") as f:
        f.write(",".join(columns) + "\n")
        for k in range(0, data.shape[0], _ROWS_PER_BLOCK):
            f.write(format_rows(data[k : k + _ROWS_PER_BLOCK]))
    return path


def require_pyarrow(path: str | Path) -> None:
    """A one-line OutputError naming ``path`` when pyarrow is not installed (checked before a
    long run, not after it)."""
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise OutputError(
            f"{path}: --format parquet needs pyarrow (pip install singletrack[dask]); or use --format csv"
        ) from None


def write_csv(path: Path, data: np.ndarray) -> None:
    """The run CSV of ``data`` in full precision (``write_table``'s defaults)."""
    write_table(path, data)


def open_parquet(path: Path, error: type[Exception] = OutputError):
    """(the pyarrow table of ``path``, its ``singletrack_meta`` as a dict, {} if absent or not
    a JSON object); a missing pyarrow or an unreadable file is one-line ``error``."""
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise error(f"{path}: reading Parquet needs pyarrow (pip install singletrack[dask])") from None
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:
        raise error(f"{path}: not a readable Parquet file ({str(exc).splitlines()[0]})") from None
    try:
        meta = json.loads((table.schema.metadata or {}).get(b"singletrack_meta", b"{}"))
    except json.JSONDecodeError:
        meta = {}
    return table, meta if isinstance(meta, dict) else {}


def read_parquet_table(path: str | Path) -> tuple[list[str], np.ndarray, dict]:
    """(columns, float64 rows, meta) of one Parquet file written by ``write_table``."""
    path = Path(path)
    table, meta = open_parquet(path)
    cols = list(table.column_names)
    if not cols:
        return cols, np.empty((0, 0)), meta
    data = np.column_stack([np.asarray(table.column(c).to_numpy(), dtype=np.float64) for c in cols])
    return cols, data, meta


def add_output_options(p, what: str) -> None:
    """``--format``, ``--every`` and ``--precision`` of a command that writes ``what``."""
    p.add_argument(
        "--format",
        dest="fmt",
        choices=FORMATS,
        default="csv",
        help=f"{what} as csv (default) or parquet (needs pyarrow: pip install singletrack[dask])",
    )
    p.add_argument(
        "--every",
        type=row_step,
        default=1,
        metavar="N",
        help="keep every N-th row (rows 0, N, 2N, ...; default 1, all rows)",
    )
    p.add_argument(
        "--precision",
        choices=PRECISIONS,
        default="full",
        help="full (default): numbers read back bit for bit; signal: rounded per column to the "
        "signal's resolution (docs/api.md#output-files), a smaller file",
    )


def row_step(text: str) -> int:
    """argparse type for ``--every``: a whole number >= 1."""
    import argparse

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1 (keep every N-th row)")
    return n
