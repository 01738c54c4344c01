"""The FMI 3.0 co-simulation slave: pythonfmu3's ``Fmi3Slave`` around ``CarFmu``.

Copied into the FMU as ``resources/singletrack_fmi3_slave_<hash>.py``
(absolute imports only, like the FMI 2 slave). pythonfmu3's C layer takes a status from
``do_step``, so here a refused step (bad input, parameter or step size) gives
the real ``fmi3Error``, with a message naming the variable; the state is left
untouched. FMI 3 needs one independent variable: ``time``.
"""

from __future__ import annotations

import math
import sys

if "numba" not in sys.modules and "scipy" not in sys.modules:
    # numba reads scipy's version at import and looks for scipy's BLAS when it first loads
    # its array functions; either loads scipy's bundled libgfortran into the host, whose exit
    # handler then aborts the process on a damaged heap (docs/fmu.md). singletrack's compiled
    # code needs neither, so both happen here with scipy hidden; then scipy is importable again.
    sys.modules["scipy"] = None  # type: ignore[assignment]
    try:
        import numba  # noqa: F401
        import numba.np.arraymath  # noqa: F401
    finally:
        del sys.modules["scipy"]

from pythonfmu3 import (
    DefaultExperiment,
    Float64,
    Fmi3Causality,
    Fmi3Slave,
    Fmi3Status,
    Fmi3StepResult,
    Fmi3Variability,
    Int32,
)

import singletrack
from singletrack.fmu.core import DESCRIPTION, CarFmu, register_variables


class Singletrack(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.car = CarFmu(self.resources, self._log)
        self.car.start_time_from_first_step = True  # pythonfmu3 never passes the start time
        self.author = "singletrack"
        self.description = DESCRIPTION
        self.version = singletrack.__version__
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=self.car.dt)
        self.register_variable(
            Float64(
                "time",
                causality=Fmi3Causality.independent,
                variability=Fmi3Variability.continuous,
                description="simulation time [s]",
                getter=lambda: self.car.model_time,
            )
        )
        register_variables(self, self.car.variables, Fmi3Causality, Fmi3Variability, Float64, Int32)

    def _log(self, message: str, warning: bool = False) -> None:
        """The C layer hands the text to the host's logger as a printf format."""
        self.log(message.replace("%", "%%"), Fmi3Status.warning if warning else Fmi3Status.error)

    def setup_experiment(self, start_time=0.0, *args):
        self.car.setup(start_time)

    def exit_initialization_mode(self):
        self.car.exit_initialization()

    # pythonfmu3's own get/set raise on a wrong type, which its C layer turns into fmi3Fatal
    def set_float64(self, vrs, values):
        self.car.checked_set(self.vars, vrs, values, Float64, "setFloat64")

    def set_int32(self, vrs, values):
        self.car.checked_set(self.vars, vrs, values, Int32, "setInt32")

    def get_float64(self, vrs):
        return self.car.checked_get(self.vars, vrs, Float64, "getFloat64", float, math.nan)

    def get_int32(self, vrs):
        return self.car.checked_get(self.vars, vrs, Int32, "getInt32", int, 0)

    def do_step(self, current_time: float, step_size: float):
        problem = self.car.step(current_time, step_size)
        if problem is not None:
            self._log(problem)
            return Fmi3StepResult(status=Fmi3Status.error)
        return Fmi3StepResult()
