"""Result tables: columns written as Parquet or CSV and read back."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..files import replaced_when_complete


class TableError(ScenarioError):
    """A result table that cannot be written where or how it was asked for (a
    ``ScenarioError``, as it was before it had a class of its own)."""


def write_table(columns: Mapping[str, np.ndarray], path: str | Path) -> Path:
    """Write columns as Parquet (``.parquet``, needs pyarrow) or CSV (``.csv``, 17 digits)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise TableError(f"table file {str(path)!r}: must end in .parquet or .csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise TableError(
                f"table file {str(path)!r}: writing Parquet needs pyarrow (pip install singletrack[dask]); "
                "or write a .csv file"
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
