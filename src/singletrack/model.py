"""What every loop calls per step, for each of the two models: the wheel model
(``vehicle.evaluate_wheels``: the default variant) and the report's model
(``vehicle.evaluate``: the thesis variant). Which one a parameter set runs is read once, in
Python, when the loop's kernel is picked (:func:`model_name`), never per step. The loops
also write the output the interfaces need beside the step's own, so that no interface
recomputes it: ``engine_running``, the engine mode of the row's state
(:func:`engine_running_output`). (The body's pose, pitch, roll and height, is the road's
under the tyres: the step's road phase writes it with the grade and bank it computes anyway.)
"""

from ._jit import jit_inline
from .params import P
from .signals import ENGINE_RUNNING, S, Y
from .vehicle import evaluate, evaluate_wheels


@jit_inline
def engine_running_output(x, y):
    """The engine-running flag of state ``x``: the row's own state, which on a reset's row is
    not the state the step starts from."""
    y[Y.ENGINE_RUNNING] = 1.0 if x[S.ENGINE_MODE] == ENGINE_RUNNING else 0.0


#: The models by name, each its step, for the loops to compile one kernel per entry (a closure
#: over the step: a kernel contains one model and calls it with no compiled level between; a
#: wrapper function costs the step's code generation again, or, inlined by numba, the arrays'
#: reference counts on every step: 7 % of test1). A kernel calls the step right after
#: :func:`engine_running_output` of the row's state, both the same way:
#: ``step(p, tab, c, x0, x, u, dt, y, advance)`` (``c``: ``tab.reshape(tab.size)``, a view made
#: once per call rather than every step); ``y`` gets every output of the current row and, with
#: ``advance``, ``x`` moves one step ``dt`` on.
MODEL_STEPS = {"wheels": evaluate_wheels, "report": evaluate}


def model_name(p) -> str:
    """Which model the packed parameters ``p`` run (a key of :data:`MODEL_STEPS`)."""
    return "wheels" if p[P.F_WHEELS] > 0.5 else "report"
