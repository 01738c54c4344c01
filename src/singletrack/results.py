"""The result table: one row per step, the docs/reference/inputs-outputs.md#outputs columns (edge units as named)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .files import replaced_when_complete
from .signals import OUTPUT_NAMES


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

    def to_csv(self, path: str | Path) -> Path:
        """Write the table: each number in the shortest form that reads back to the same float."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_csv(path, self.data)
        return path

    def to_csv_in(self, folder: str | Path) -> Path:
        """Write ``folder/<name>.csv`` (the name checked: never a path outside ``folder``)."""
        from .names import output_path

        return self.to_csv(output_path(folder, self.name, ".csv"))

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


_TRAILING_POINT_ZERO = re.compile(r"\.0(?=[,\n])")
_ROWS_PER_BLOCK = 4096


def format_rows(data: np.ndarray) -> str:
    """CSV lines for ``data``: Python's shortest round-trip ``repr`` of each float, without a
    trailing ``.0`` (``3`` not ``3.0``) and without negative zero, so ``float(text)`` gives the
    value back bit for bit (-0.0 reads back as 0.0, which compares equal)."""
    clean = data + 0.0  # -0.0 + 0.0 is +0.0 in round-to-nearest
    text = "\n".join(",".join(map(repr, row)) for row in clean.tolist()) + "\n"
    return _TRAILING_POINT_ZERO.sub("", text)


def write_csv(path: Path, data: np.ndarray) -> None:
    with replaced_when_complete(path) as tmp, open(tmp, "w", newline="\n") as f:
        f.write(",".join(OUTPUT_NAMES) + "\n")
        for k in range(0, data.shape[0], _ROWS_PER_BLOCK):
            f.write(format_rows(data[k : k + _ROWS_PER_BLOCK]))
