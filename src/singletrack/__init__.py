"""singletrack: the complete single-track (bicycle) car model for driving simulators.

Engine map, clutch, 6-speed gearbox with reverse, final drive, driving
resistances, brakes with load transfer, handbrake, Magic Formula tyres,
lateral and yaw dynamics and position, driven by cockpit inputs.
"""

from .batch import simulate_many
from .errors import InputError, ParameterError, ScenarioError, SingletrackError
from .params import Vehicle, geometric_ratios, load_vehicle
from .results import Result
from .scenario import Scenario, builtin_scenario_names, load_scenario
from .signals import INPUT_NAMES, OUTPUT_NAMES
from .simulation import Outputs, Simulator, simulate

__version__ = "0.1.0"

__all__ = [
    "simulate",
    "simulate_many",
    "Simulator",
    "Outputs",
    "Result",
    "Scenario",
    "Vehicle",
    "load_vehicle",
    "load_scenario",
    "geometric_ratios",
    "builtin_scenario_names",
    "INPUT_NAMES",
    "OUTPUT_NAMES",
    "SingletrackError",
    "ParameterError",
    "ScenarioError",
    "InputError",
    "__version__",
]
