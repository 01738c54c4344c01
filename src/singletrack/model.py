"""The step every loop calls, one compiled function per model: :func:`wheel_model_step`
(the wheel model, ``vehicle.evaluate_wheels``: the default variant) and
:func:`report_model_step` (the report's model, ``vehicle.evaluate``: the thesis variant).
Which one a parameter set runs is read once, in Python, when the loop's kernel is picked
(:func:`model_name`), never per step. Each writes the output the interfaces need beside
the step's own, so that no interface recomputes it: ``engine_running``, the engine mode of
the row's state. (The body's pose, pitch, roll and height, is the road's under the tyres:
the step's road phase writes it with the grade and bank it computes anyway.)

A loop compiled once per model (``_jit.Kernels``) calls its model step directly: one call
level around the whole step, which keeps the compile short (docs/performance.md).
"""

from ._jit import jit_inline, jit_inline_ir
from .params import P
from .signals import ENGINE_RUNNING, S, Y
from .vehicle import evaluate, evaluate_wheels


@jit_inline
def engine_running_output(x, y):
    """The engine-running flag of state ``x``: the row's own state, which on a reset's row is
    not the state the step starts from."""
    y[Y.ENGINE_RUNNING] = 1.0 if x[S.ENGINE_MODE] == ENGINE_RUNNING else 0.0


@jit_inline_ir
def wheel_model_step(p, tab, c, x0, x, u, dt, y, advance):
    """The wheel model: ``y`` gets every output of the current row and, with ``advance``,
    ``x`` moves one step ``dt`` on (else it stays). ``c`` is ``tab.reshape(tab.size)`` (a
    view) from the caller, made once per call rather than every step."""
    engine_running_output(x, y)  # of the row's state, before the step advances it
    evaluate_wheels(p, tab, c, x0, x, u, dt, y, advance)


@jit_inline_ir
def report_model_step(p, tab, c, x0, x, u, dt, y, advance):
    """The report's model, called as :func:`wheel_model_step` (``c`` unused)."""
    engine_running_output(x, y)
    evaluate(p, tab, x0, x, u, dt, y, advance)


#: The model steps by name: the loops compile one kernel per entry.
MODEL_STEPS = {"wheels": wheel_model_step, "report": report_model_step}


def model_name(p) -> str:
    """Which model the packed parameters ``p`` run (a key of :data:`MODEL_STEPS`)."""
    return "wheels" if p[P.F_WHEELS] > 0.5 else "report"
