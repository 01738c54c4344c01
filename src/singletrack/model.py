"""The step every loop calls: :func:`vehicle.vehicle_step` (or ``vehicle_outputs``) and the
output the interfaces need beside the step's own, so that no interface recomputes it:
``engine_running``, the engine mode of the row's state. (The body's pose, pitch, roll and
height, is the road's under the tyres: the step's road phase writes it with the grade and
bank it computes anyway.)
"""

from ._jit import jit_inline
from .signals import ENGINE_RUNNING, S, Y
from .vehicle import vehicle_outputs, vehicle_step, vehicle_step_flat


@jit_inline
def engine_running_output(x, y):
    """The engine-running flag of state ``x``: the row's own state, which on a reset's row is
    not the state the step starts from."""
    y[Y.ENGINE_RUNNING] = 1.0 if x[S.ENGINE_MODE] == ENGINE_RUNNING else 0.0


@jit_inline
def model_step(p, tab, x0, x, u, dt, y):
    """Advance ``x`` by one step ``dt``; ``y`` gets every output of the current row. For a
    caller that steps once per call; a loop flattens the table once, for :func:`model_step_flat`."""
    engine_running_output(x, y)  # of the row's state, before the step advances it
    vehicle_step(p, tab, x0, x, u, dt, y)


@jit_inline
def model_step_flat(p, tab, c, x0, x, u, dt, y):
    """:func:`model_step` with ``c`` = ``tab.reshape(tab.size)`` from the caller
    (:func:`vehicle.vehicle_step_flat`)."""
    engine_running_output(x, y)
    vehicle_step_flat(p, tab, c, x0, x, u, dt, y)


@jit_inline
def model_outputs(p, tab, x0, x, u, dt, y):
    """Every output of state ``x`` under inputs ``u``, leaving ``x`` as it is."""
    engine_running_output(x, y)
    vehicle_outputs(p, tab, x0, x, u, dt, y)
