"""Domain randomisation tables: which vehicle parameters vary, and how.

A table reads like the ``[random]`` / ``[grid]`` part of a sweep file (``docs/gym.md``)::

    [random]
    seed = 7
    n = 32                                            # parameter sets in the pool
    "body.mass_kg" = { low = 1250.0, high = 1650.0 }  # uniform, file units
    "environment.road_friction" = [0.7, 0.85, 1.0]    # one of these
    "tyre_front.b_per_rad" = { scale_low = 0.9, scale_high = 1.1 }  # times the base value

or ``[grid]`` with ``"key" = [values]`` (every combination). It expands to a *pool* of
parameter sets, built once from the table's own seed; every episode of every car draws one
set from the pool with the car's own random numbers. Each set is the base vehicle's
``Vehicle.with_values`` of that point, so it is validated like a vehicle file and packed by
``params.pack``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..params import SCHEMA_BY_PATH, Vehicle

#: Pool sizes allowed.
MAX_POOL = 100_000

#: The table ``randomise=True`` uses: mass, friction and tyre cornering stiffness (B) scaling.
DEFAULT_TABLE: dict[str, Any] = {
    "random": {
        "seed": 0,
        "n": 64,
        "body.mass_kg": {"scale_low": 0.85, "scale_high": 1.15},
        "environment.road_friction": {"low": 0.7, "high": 1.05},
        "tyre_front.b_per_rad": {"scale_low": 0.9, "scale_high": 1.1},
        "tyre_rear.b_per_rad": {"scale_low": 0.9, "scale_high": 1.1},
    }
}


def _key(label: str, key: str) -> None:
    k = SCHEMA_BY_PATH.get(key)
    if k is None or k.kind != "float":
        numeric = [p for p, s in SCHEMA_BY_PATH.items() if s.kind == "float"]
        raise ScenarioError(
            f"{label}: '{key}' is not a numeric vehicle parameter (for example: {', '.join(numeric[:5])}, ...)"
        )


def _number(label: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{label} = {v!r}: must be a finite number")
    return float(v)


def _int(label: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ScenarioError(f"{label} = {v!r}: must be an integer in [{lo}, {hi}]")
    return v


def _random_column(label: str, key: str, spec: Any, base: float, rng: np.random.Generator, n: int) -> np.ndarray:
    where = f"{label}: random.{key}"
    if isinstance(spec, list):
        if not spec:
            raise ScenarioError(f"{where}: the list of choices must not be empty")
        choices = np.asarray([_number(f"{where}[{i}]", v) for i, v in enumerate(spec)])
        return choices[rng.integers(0, len(choices), size=n)]
    if isinstance(spec, Mapping) and set(spec) in ({"low", "high"}, {"scale_low", "scale_high"}):
        scaled = "scale_low" in spec
        lo_name, hi_name = ("scale_low", "scale_high") if scaled else ("low", "high")
        lo = _number(f"{where}.{lo_name}", spec[lo_name])
        hi = _number(f"{where}.{hi_name}", spec[hi_name])
        if not lo <= hi:
            raise ScenarioError(f"{where}: {lo_name} = {lo:g} must not exceed {hi_name} = {hi:g}")
        draws = rng.uniform(lo, hi, size=n)
        return draws * base if scaled else draws
    raise ScenarioError(
        f"{where} = {spec!r}: must be {{low, high}} (uniform), {{scale_low, scale_high}} "
        "(uniform factor on the base vehicle's value) or a list of values"
    )


def pool_points(table: Mapping[str, Any] | str | Path, base: Vehicle, label: str = "") -> list[dict[str, float]]:
    """The table's parameter points (file units), one dict per parameter set of the pool."""
    if isinstance(table, (str, Path)):
        path = Path(table)
        if not path.is_file():
            raise ScenarioError(f"randomisation table '{path}': no such file")
        try:
            table = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
        label = label or str(path)
    label = label or "randomisation"
    if not isinstance(table, Mapping) or set(table) - {"random", "grid"} or len(table) != 1:
        raise ScenarioError(f"{label}: must hold exactly one table, [random] or [grid]")
    if "grid" in table:
        grid = table["grid"]
        if not isinstance(grid, Mapping) or not grid:
            raise ScenarioError(f"{label}: [grid] must be a table of 'section.key' = [values]")
        axes = []
        for key, vals in grid.items():
            _key(label, key)
            if not isinstance(vals, list) or not vals:
                raise ScenarioError(f"{label}: grid.{key} = {vals!r}: must be a non-empty list of values")
            axes.append([_number(f"{label}: grid.{key}[{i}]", v) for i, v in enumerate(vals)])
        points = [dict(zip(grid, combo, strict=True)) for combo in product(*axes)]
        if len(points) > MAX_POOL:
            raise ScenarioError(f"{label}: the grid has {len(points)} points, at most {MAX_POOL} allowed")
        return points
    rnd = table["random"]
    if not isinstance(rnd, Mapping):
        raise ScenarioError(f"{label}: [random] must be a table")
    seed = _int(f"{label}: random.seed", rnd.get("seed"), 0, 2**63 - 1)
    n = _int(f"{label}: random.n", rnd.get("n"), 1, MAX_POOL)
    keys = [k for k in rnd if k not in ("seed", "n")]
    if not keys:
        raise ScenarioError(f"{label}: [random] needs at least one 'section.key' = {{low = .., high = ..}}")
    rng = np.random.default_rng(seed)
    columns = {}
    for key in keys:
        _key(label, key)
        columns[key] = _random_column(label, key, rnd[key], float(base.values[key]), rng, n)
    return [{k: float(columns[k][i]) for k in keys} for i in range(n)]


def pool_vehicles(table: Mapping[str, Any] | str | Path | None, base: Vehicle) -> list[Vehicle]:
    """The pool's vehicles: the base vehicle alone without a table."""
    if table is None:
        return [base]
    return [base.with_values(point) for point in pool_points(table, base)]
