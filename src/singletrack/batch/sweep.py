"""Sweep files: a scenario and vehicle-parameter keys with values, as a full grid or a seeded
random sample (``load_sweep``); ``run_sweep`` turns one into a table with a row per job."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..files import parse_toml, read_text
from ..inputs import check_dt
from ..names import check_name, name_problem
from ..params import SCHEMA
from .jobs import Job, JobResult
from .kernels import SUMMARY_NAMES
from .run import simulate_many

SWEEP_KEYS = {"name", "scenario", "vehicle", "variant", "dt_s", "grid", "random", "traces"}
_SCHEMA_BY_PATH = {k.path: k for k in SCHEMA}


@dataclass
class Sweep:
    """A scenario plus parameter keys with values: ``points`` is the list of
    parameter dicts (file units), one per job."""

    name: str
    scenario: Any
    vehicle: Any
    variant: str | None
    dt: float | None
    keys: list[str]
    points: list[dict[str, float]]
    mode: str
    seed: int | None = None
    source: str = "<dict>"

    def jobs(self) -> list[Job]:
        return [
            Job(self.scenario, self.vehicle, dict(pt), self.variant, self.dt, tag=i) for i, pt in enumerate(self.points)
        ]


def _sweep_key(label: str, key: str) -> None:
    k = _SCHEMA_BY_PATH.get(key)
    if k is None or k.kind not in ("float", "int"):
        numeric = [p for p, s in _SCHEMA_BY_PATH.items() if s.kind in ("float", "int") and p != "schema_version"]
        raise ScenarioError(
            f"{label}: parameter key '{key}' is not a numeric vehicle parameter "
            f"(for example: {', '.join(numeric[:6])}, ...)"
        )


def _sweep_number(label: str, key: str, v: Any, param: str | None = None) -> float:
    """A finite number, within the vehicle schema's range of ``param`` if given."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{label}: {key} = {v!r}: must be a finite number")
    k = _SCHEMA_BY_PATH.get(param) if param else None
    if k is not None and k.lo is not None and k.hi is not None and not (k.lo <= v <= k.hi):
        raise ScenarioError(f"{label}: {key} = {v!r}: out of range, allowed [{k.lo:g}, {k.hi:g}] ({param})")
    return float(v)


def sweep_from_dict(data: Mapping[str, Any], label: str = "<dict>", base: Path | None = None) -> Sweep:
    """Check a sweep table and expand it to its list of parameter points."""
    for k in data:
        if k not in SWEEP_KEYS:
            raise ScenarioError(f"{label}: unknown key '{k}' (allowed: {', '.join(sorted(SWEEP_KEYS))})")
    if "scenario" not in data or not isinstance(data["scenario"], str):
        raise ScenarioError(f"{label}: scenario: required, a built-in scenario name or a path")
    scenario = data["scenario"]
    if base is not None and not Path(scenario).is_absolute() and (base / scenario).is_file():
        scenario = str(base / scenario)
    vehicle = data.get("vehicle")
    if vehicle is not None:
        if not isinstance(vehicle, str):
            raise ScenarioError(f"{label}: vehicle = {vehicle!r}: must be a built-in name or a path")
        if base is not None and not Path(vehicle).is_absolute() and (base / vehicle).is_file():
            vehicle = str(base / vehicle)
    variant = data.get("variant")
    if variant is not None and variant not in ("default", "thesis"):
        raise ScenarioError(f"{label}: variant = {variant!r}: allowed values are default, thesis")
    dt = None
    if "dt_s" in data:
        dt = check_dt(data["dt_s"], f"{label}: dt_s")
    has_grid = "grid" in data
    has_random = "random" in data
    if has_grid == has_random:
        raise ScenarioError(f"{label}: give exactly one of [grid] or [random]")
    name = check_name(label, "name", data["name"]) if "name" in data else "sweep"
    if "name" not in data and label != "<dict>" and name_problem(Path(label).stem) is None:
        name = Path(label).stem
    if has_grid:
        grid = data["grid"]
        if not isinstance(grid, Mapping) or not grid:
            raise ScenarioError(f"{label}: [grid] must be a table of 'section.key' = [values]")
        keys = list(grid)
        axes = []
        for key in keys:
            _sweep_key(label, key)
            vals = grid[key]
            if not isinstance(vals, list) or not vals:
                raise ScenarioError(f"{label}: grid.{key} = {vals!r}: must be a non-empty list of values")
            axes.append([_sweep_number(label, f"grid.{key}[{i}]", v, key) for i, v in enumerate(vals)])
        points = [dict(zip(keys, combo, strict=True)) for combo in product(*axes)]
        return Sweep(name, scenario, vehicle, variant, dt, keys, points, "grid", None, label)
    rnd = data["random"]
    if not isinstance(rnd, Mapping):
        raise ScenarioError(f"{label}: [random] must be a table")
    seed = rnd.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{label}: random.seed = {seed!r}: required, a non-negative integer")
    n = rnd.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 10_000_000:
        raise ScenarioError(f"{label}: random.n = {n!r}: required, an integer in [1, 10000000]")
    keys = [k for k in rnd if k not in ("seed", "n")]
    if not keys:
        raise ScenarioError(f"{label}: [random] needs at least one 'section.key' = {{low = .., high = ..}}")
    rng = np.random.default_rng(seed)
    columns: dict[str, np.ndarray] = {}
    for key in keys:
        _sweep_key(label, key)
        spec = rnd[key]
        if isinstance(spec, list):
            choices = [_sweep_number(label, f"random.{key}[{i}]", v, key) for i, v in enumerate(spec)]
            if not choices:
                raise ScenarioError(f"{label}: random.{key}: the list of choices must not be empty")
            columns[key] = np.asarray(choices)[rng.integers(0, len(choices), size=n)]
        elif isinstance(spec, Mapping) and set(spec) == {"low", "high"}:
            lo = _sweep_number(label, f"random.{key}.low", spec["low"], key)
            hi = _sweep_number(label, f"random.{key}.high", spec["high"], key)
            if not lo <= hi:
                raise ScenarioError(f"{label}: random.{key}: low = {lo:g} must not exceed high = {hi:g}")
            columns[key] = rng.uniform(lo, hi, size=n)
        else:
            raise ScenarioError(
                f"{label}: random.{key} = {spec!r}: must be {{low = .., high = ..}} "
                "(uniform) or a list of values to choose from"
            )
    points = [{k: float(columns[k][i]) for k in keys} for i in range(n)]
    return Sweep(name, scenario, vehicle, variant, dt, keys, points, "random", seed, label)


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep TOML file (paths inside it are relative to the file)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"sweep file '{path}': no such file")
    data = parse_toml(read_text(path, str(path), ScenarioError), str(path), ScenarioError)
    return sweep_from_dict(data, str(path), path.parent)


def sweep_table(sweep: Sweep, results: Sequence[JobResult]) -> dict[str, np.ndarray]:
    """Columns of the result table: job index, the parameter values, the summary."""
    cols: dict[str, np.ndarray] = {"job": np.arange(len(results), dtype=np.int64)}
    for k in sweep.keys:
        cols[k] = np.asarray([pt[k] for pt in sweep.points], dtype=np.float64)
    for name in SUMMARY_NAMES:
        cols[name] = np.asarray([r.summary[name] for r in results], dtype=np.float64)
    return cols


def run_sweep(
    sweep: Sweep,
    executor: Any = None,
    traces: bool = False,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_result: Callable[[int, JobResult], None] | None = None,
) -> tuple[dict[str, np.ndarray], list[JobResult]]:
    """Run all jobs of a sweep; returns (table columns, job results)."""
    results = simulate_many(
        sweep.jobs(), executor, traces=traces, workers=workers, progress=progress, on_result=on_result
    )
    return sweep_table(sweep, results), results
