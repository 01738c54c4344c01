"""The FMI 2.0 co-simulation slave: pythonfmu's ``Fmi2Slave`` around ``CarFmu``.

This file is copied into the FMU as ``resources/singletrack_fmi2_slave_<hash>.py``
and imported there as a top-level module, so it uses absolute imports only; the
car (``singletrack.fmu.core`` and the model) comes from the ``singletrack``
installed in the host's Python.

Why refusals are Discard: pythonfmu 0.7's C layer turns a Python exception
in any callback into ``fmi2Fatal`` and then drops the Python object, so a
later call would crash the host; ``do_step`` returning False is its only
other non-OK status (``fmi2Discard``). So nothing here raises: a problem the
host can fix is logged with status ``fmi2Error`` naming the variable, and the
step is refused with Discard, state untouched.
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

if locals() is not globals():
    # pythonfmu 0.7's C layer imports this module, then runs its source once more with a
    # locals dict of its own, and afterwards releases one reference to this module's globals
    # that it never held (PyModule_GetDict lends it). Left so, the dict is freed while the
    # module and its functions still use it, and the host aborts at exit on the damaged heap
    # (docs/fmu.md). Taking that one reference here, on the run that pythonfmu makes, evens it.
    import ctypes

    ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

import singletrack
from singletrack.fmu.core import CONFIG_NAME, DESCRIPTION, MODEL_NAME, CarFmu, register_variables  # noqa: F401 (used by build)


class _NoSuchType:
    """This FMU has no Boolean or String variables."""


class Singletrack(Fmi2Slave):
    author = "singletrack"
    description = DESCRIPTION

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.car = CarFmu(self.resources, self._log)
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=self.car.dt)
        self.version = singletrack.__version__
        register_variables(self, self.car.variables, Fmi2Causality, Fmi2Variability, Real, Integer)

    def _log(self, message: str, warning: bool = False) -> None:
        """The C layer hands the text to the host's logger as a printf format."""
        self.log(message.replace("%", "%%"), Fmi2Status.warning if warning else Fmi2Status.error)

    def setup_experiment(self, start_time=0.0, stop_time=None, tolerance=None):
        """pythonfmu's C layer passes only the start time."""
        self.car.setup(start_time)

    def exit_initialization_mode(self):
        self.car.exit_initialization()

    # pythonfmu's own get/set raise on a wrong type, which its C layer turns into fmi2Fatal
    def set_real(self, vrs, values):
        self.car.checked_set(self.vars, vrs, values, Real, "setReal")

    def set_integer(self, vrs, values):
        self.car.checked_set(self.vars, vrs, values, Integer, "setInteger")

    def set_boolean(self, vrs, values):
        self.car.checked_set(self.vars, vrs, values, _NoSuchType, "setBoolean")

    def set_string(self, vrs, values):
        self.car.checked_set(self.vars, vrs, values, _NoSuchType, "setString")

    def get_real(self, vrs):
        return self.car.checked_get(self.vars, vrs, Real, "getReal", float, math.nan)

    def get_integer(self, vrs):
        return self.car.checked_get(self.vars, vrs, Integer, "getInteger", int, 0)

    def get_boolean(self, vrs):
        return self.car.checked_get(self.vars, vrs, _NoSuchType, "getBoolean", bool, False)

    def get_string(self, vrs):
        return self.car.checked_get(self.vars, vrs, _NoSuchType, "getString", str, "")

    def do_step(self, current_time: float, step_size: float) -> bool:
        problem = self.car.step(current_time, step_size)
        if problem is not None:
            self._log(problem)
            return False
        return True
