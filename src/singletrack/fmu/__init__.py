"""FMU export: the car as an FMI 2.0 (pythonfmu) or FMI 3.0 (pythonfmu3)
co-simulation unit, for Simulink, Dymola, OpenModelica, co-simulation
masters and FMPy.

``build_fmu(path, vehicle=None, variant="default", dt=0.001, fmi=2)`` writes it;
``fmpy_inputs(scenario)`` turns a scenario into FMPy's structured input
array. The FMU runs the ``singletrack`` installed in the host's Python.
"""

from .build import FmuBuildError, build_fmu

__all__ = ["build_fmu", "FmuBuildError"]
