"""What a check produces: metrics (reference, measured, tolerance, pass) and a figure."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from ..params import Vehicle
from ..results import Result
from ..scenario import scenario_from_dict
from ..simulation import simulate


@dataclass
class Metric:
    """One compared number. ``kind``: 'rel' |m/r - 1| <= tol, 'abs' |m - r| <= tol,
    'max' m <= r + tol, 'min' m >= r - tol, 'band' lo <= m <= hi with ref = (lo, hi)."""

    name: str
    reference: float | tuple[float, float]
    measured: float
    tolerance: float
    unit: str = ""
    kind: str = "abs"
    #: shown and marked, but not counted in the verdict (a comparison with a figure
    #: that is itself inconsistent with the parameters, see the check's notes)
    advisory: bool = False

    @property
    def band(self) -> tuple[float, float]:
        """The (lo, hi) reference of a 'band' metric."""
        if not isinstance(self.reference, tuple):
            raise TypeError(f"{self.name}: reference {self.reference!r} is not a (lo, hi) band")
        return self.reference

    @property
    def value(self) -> float:
        """The single reference value of a metric that is not a band."""
        if isinstance(self.reference, tuple):
            raise TypeError(f"{self.name}: reference {self.reference!r} is a band, not one value")
        return self.reference

    @property
    def passed(self) -> bool:
        m = self.measured
        if not isinstance(m, (int, float)) or math.isnan(m):
            return False
        if self.kind == "band":
            lo, hi = self.band
            return lo <= m <= hi
        r = self.value
        if self.kind == "rel":
            return abs(m / r - 1.0) <= self.tolerance if r != 0 else abs(m) <= self.tolerance
        if self.kind == "max":
            return m <= r + self.tolerance
        if self.kind == "min":
            return m >= r - self.tolerance
        return abs(m - r) <= self.tolerance

    @property
    def deviation(self) -> str:
        if self.kind == "band" or isinstance(self.reference, tuple):
            return ""
        r = self.value
        if self.kind == "rel" and r != 0:
            return f"{100.0 * (self.measured / r - 1.0):+.3f} %"
        return f"{self.measured - r:+.4g} {self.unit}".strip()

    def tolerance_text(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        if self.kind == "band":
            return "inside the band"
        if self.kind == "rel":
            return f"±{100.0 * self.tolerance:.3g} %"
        if self.kind == "max":
            return f"≤ reference + {self.tolerance:.3g}{u}" if self.tolerance else "≤ reference"
        if self.kind == "min":
            return f"≥ reference − {self.tolerance:.3g}{u}" if self.tolerance else "≥ reference"
        return f"±{self.tolerance:.3g}{u}"

    def reference_text(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        if self.kind == "band":
            lo, hi = self.band
            return f"[{_fmt(lo)}, {_fmt(hi)}]{u}"
        return f"{_fmt(self.value)}{u}"

    def measured_text(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        return f"{_fmt(self.measured)}{u}"


def grid_and_legend(axs, xlabel: str | None = None, **legend) -> None:
    """Grid and legend on each panel of a check's figure (and the x label they share, if given):
    the way every check's figure is finished, in one place."""
    for ax in axs:
        if xlabel is not None:
            ax.set_xlabel(xlabel)
        ax.grid(True)
        ax.legend(**legend)


def _fmt(x: float) -> str:
    if isinstance(x, float) and (math.isinf(x) or math.isnan(x)):
        return str(x)
    return f"{x:.5g}"


@dataclass
class CheckResult:
    """A check: what it compares with, why its tolerances are what they are, the
    numbers, and a figure function ``plot(plt) -> Figure`` (model solid, reference dashed)."""

    key: str
    title: str
    reference: str
    justification: list[str]
    metrics: list[Metric]
    plot: Callable | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(m.passed for m in self.metrics if not m.advisory)


@dataclass
class Context:
    """What every check needs: the car, the variant, the step, quick or full."""

    vehicle: Vehicle
    variant: str = "default"
    dt: float = 0.001
    quick: bool = False

    def run(
        self,
        name: str,
        duration: float,
        inputs: dict,
        initial: dict | None = None,
        dt: float | None = None,
        path=None,
        variant: str | None = None,
    ) -> Result:
        """Run a scenario given as a dict, on this context's car and variant."""
        data = {"name": name, "duration_s": duration, "inputs": inputs}
        if initial:
            data["initial"] = initial
        if path is not None:
            data["path"] = [[float(x), float(y)] for x, y in path]
        sc = scenario_from_dict(data, f"<validation {name}>")
        return simulate(sc, vehicle=self.vehicle, variant=variant or self.variant, dt=dt or self.dt)

    def run_with(self, vehicle, name, duration, inputs, initial=None, driver_aids=None, dt=None) -> Result:
        """Run a scenario given as a dict on another car (default variant), with driver aids."""
        data = {"name": name, "duration_s": duration, "inputs": inputs}
        if initial:
            data["initial"] = initial
        sc = scenario_from_dict(data, f"<validation {name}>")
        return simulate(sc, vehicle=vehicle, variant="default", dt=dt or self.dt, driver_aids=driver_aids)

    def run_builtin(self, name: str, dt: float | None = None, variant: str | None = None) -> Result:
        """Run a built-in scenario (test1 ...) on this context's car."""
        return simulate(name, vehicle=self.vehicle, variant=variant or self.variant, dt=dt or self.dt)


#: a car with a torque converter, its lock-up closed in every gear at every speed: engine and
#: gearbox then joined by the friction clutch, as in a car without one
LOCKED_CONVERTER = {
    "torque_converter.lockup_min_gear": 1,
    "torque_converter.lockup_min_speed_mps": 0.0,
    "torque_converter.lockup_coast_release_mps": 0.0,
}

LOCKED_NOTE = (
    "run with the car's torque converter locked in every gear at every speed: this check's reference is "
    'the friction clutch\'s (the converter itself: tests/test_torque_converter.py, docs/model.md "Torque converter")'
)


def clutch_context(ctx: Context) -> tuple[Context, list[str]]:
    """``ctx`` for a check whose reference is the friction clutch's (launch, shifts, restarts):
    a car with a torque converter runs with its lock-up held closed, and the note says so."""
    if "torque_converter.k_factor_stall_rpmpsqrtnm" not in ctx.vehicle.values:
        return ctx, []
    return replace(ctx, vehicle=ctx.vehicle.with_values(LOCKED_CONVERTER)), [LOCKED_NOTE]
