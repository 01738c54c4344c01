"""The two models' steps, the door the kernels use (:data:`model.MODEL_STEPS`).

``evaluate_wheels(p, tab, c, x0, x, u, dt, y, advance)`` (default, every vehicle file: wheel
spin states, transient slip, PAC2002 tyres, driver aids; :mod:`models.wheels`) and
``evaluate(p, tab, c, x0, x, u, dt, y, advance)`` (thesis, the report's model;
:mod:`models.report`) write the outputs of the *current* row into ``y`` (index ``Y``, SI
units) and, with ``advance``, move the state ``x`` (index ``S``) on by one fixed step ``dt``
under the cockpit inputs ``u`` (index ``U``); ``x0`` is the state a reset returns to and
``c`` the table ``tab`` as one row. A kernel holds one of them, chosen when it is built, never
per step. Integration is semi-implicit (symplectic) Euler: velocities and engine speed are
advanced with the forces at t_k, then positions with the new velocities (heading at the
midpoint); discrete modes (clutch locked/slipping, wheel or car held at rest) are decided at
the step boundary (docs/model.md).
"""

from .models.report import evaluate
from .models.wheels import evaluate_wheels

__all__ = ["evaluate", "evaluate_wheels"]
