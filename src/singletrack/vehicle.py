"""One vehicle step: the door the kernels use.

``vehicle_step(p, tab, x0, x, u, dt, y)`` advances the state ``x`` (index ``S``) by one
fixed step ``dt`` under the cockpit inputs ``u`` (index ``U``) and writes the outputs of
the *current* row into ``y`` (index ``Y``, SI units). Everything the car remembers is in
``x``; ``x0`` is the state a reset returns to. ``vehicle_outputs`` gives the same row
without touching ``x``.

Two models, one per variant, each a short sequence of phases in :mod:`singletrack.models`:
:func:`evaluate_wheels` (default, every vehicle file: wheel spin states, transient slip,
PAC2002 tyres, driver aids; :mod:`models.wheels`) and :func:`evaluate` (thesis, the
report's model; :mod:`models.report`). Integration is semi-implicit (symplectic) Euler:
velocities and engine speed are advanced with the forces at t_k, then positions with the
new velocities (heading at the midpoint); discrete modes (clutch locked/slipping, wheel or
car held at rest) are decided at the step boundary (docs/model.md, docs/architecture.md).
"""

from ._jit import jit_inline
from .models.report import evaluate
from .models.wheels import evaluate_wheels
from .params import P

__all__ = ["evaluate", "evaluate_wheels", "vehicle_outputs", "vehicle_step", "vehicle_step_flat"]


@jit_inline
def vehicle_step(p, tab, x0, x, u, dt, y):
    """Advance ``x`` by one step ``dt``; ``y`` gets the outputs of the current row. For a
    caller that steps once per call; a loop flattens the table once, for :func:`vehicle_step_flat`."""
    if p[P.F_WHEELS] > 0.5:
        evaluate_wheels(p, tab, tab.reshape(tab.size), x0, x, u, dt, y, True)
    else:
        evaluate(p, tab, x0, x, u, dt, y, True)


@jit_inline
def vehicle_step_flat(p, tab, c, x0, x, u, dt, y):
    """:func:`vehicle_step` with ``c`` = ``tab.reshape(tab.size)`` (a view) from the caller: the
    table as one row, where the PAC2002 coefficients are read at offsets. A reshape is a call
    into numba's runtime, so a loop makes it once rather than every step."""
    if p[P.F_WHEELS] > 0.5:
        evaluate_wheels(p, tab, c, x0, x, u, dt, y, True)
    else:
        evaluate(p, tab, x0, x, u, dt, y, True)


@jit_inline
def vehicle_outputs(p, tab, x0, x, u, dt, y):
    """The outputs row of state ``x`` under inputs ``u``, leaving ``x`` as it is."""
    if p[P.F_WHEELS] > 0.5:
        evaluate_wheels(p, tab, tab.reshape(tab.size), x0, x, u, dt, y, False)
    else:
        evaluate(p, tab, x0, x, u, dt, y, False)
