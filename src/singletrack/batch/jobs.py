"""A job (scenario, vehicle, overrides, step), its result, and the checks and preparation
that turn one into a ready run before anything is sent to a worker."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from ..params import VARIANTS, load_vehicle
from ..results import Result
from ..scenario import load_scenario
from ..simulation import PreparedRun, check_run_size, n_rows_for, resolve_run


@dataclass
class Job:
    """One run: a scenario, a vehicle (name, path or :class:`Vehicle`), and
    optionally parameter overrides in file units (``{"body.mass_kg": 1500}``),
    a variant and a step. ``tag`` travels with the job untouched."""

    scenario: Any
    vehicle: Any = None
    overrides: dict[str, Any] = field(default_factory=dict)
    variant: str | None = None
    dt: float | None = None
    tag: Any = None


@dataclass
class JobResult:
    """What a job gives back: its summary (``SUMMARY_NAMES``) and, when traces
    were asked for, the full :class:`Result`."""

    job: Job
    summary: dict[str, float]
    result: Result | None = None


def as_job(item: Any) -> Job:
    """A :class:`Job` from a Job, a (scenario, vehicle[, overrides]) tuple, a
    mapping with Job's fields, or a bare scenario."""
    if isinstance(item, Job):
        return item
    if isinstance(item, Mapping):
        unknown = set(item) - {"scenario", "vehicle", "overrides", "variant", "dt", "tag"}
        if unknown:
            raise ScenarioError(
                f"job {dict(item)!r}: unknown field(s) {', '.join(sorted(unknown))} "
                "(allowed: scenario, vehicle, overrides, variant, dt, tag)"
            )
        if "scenario" not in item:
            raise ScenarioError(f"job {dict(item)!r}: 'scenario' is required")
        return Job(**item)
    if isinstance(item, tuple):
        if not 1 <= len(item) <= 3:
            raise ScenarioError(f"job {item!r}: a tuple must be (scenario, vehicle[, overrides])")
        return Job(*item)
    return Job(item)


def prepare_job(job: Job, cache: dict | None = None) -> PreparedRun:
    """The job's PreparedRun. ``cache`` keeps scenario and vehicle files parsed
    once per call of ``run_jobs_here`` (files are parsed and checked in about
    1.4 ms, more than a short job runs), keyed by name or path as given."""
    cache = {} if cache is None else cache

    def cached(kind, key, load):
        if not isinstance(key, (str, Path)) and key is not None:
            return load(key)  # already a Scenario / Vehicle object
        k = (kind, str(key))
        if k not in cache:
            cache[k] = load(key)
        return cache[k]

    scenario = cached("scenario", job.scenario, load_scenario)
    vehicle = job.vehicle if job.vehicle is not None else scenario.vehicle
    vehicle = cached("vehicle", vehicle, load_vehicle)
    if job.overrides:
        vehicle = vehicle.with_values(dict(job.overrides))
    return PreparedRun(scenario, vehicle, job.variant, job.dt)


def check_job(job: Job, cache: dict) -> None:
    """Everything about a job that can be wrong before it runs (the scenario and
    vehicle files, the overrides, variant, dt and size), checked in this process:
    a typo is one line here instead of a traceback from a worker. Cheaper than
    preparing the run (no packing)."""
    scenario = load_scenario(job.scenario) if not isinstance(job.scenario, (str, Path)) else None
    if scenario is None:
        key = ("scenario", str(job.scenario))
        if key not in cache:
            cache[key] = load_scenario(job.scenario)
        scenario = cache[key]
    vehicle = job.vehicle if job.vehicle is not None else scenario.vehicle
    if isinstance(vehicle, (str, Path)) or vehicle is None:
        key = ("vehicle", str(vehicle))
        if key not in cache:
            cache[key] = load_vehicle(vehicle)
        vehicle = cache[key]
    else:
        vehicle = load_vehicle(vehicle)
    if job.overrides:
        vehicle = vehicle.with_values(dict(job.overrides))
    variant = job.variant if job.variant is not None else (scenario.variant or "default")
    if variant not in VARIANTS:
        raise ScenarioError(f"variant = {variant!r}: allowed values are {', '.join(VARIANTS)}")
    _sc, _veh, _var, dt = resolve_run(scenario, vehicle, variant, job.dt)
    check_run_size(n_rows_for(scenario.duration_s, dt), scenario.source)
