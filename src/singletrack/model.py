"""The step every loop calls: :func:`vehicle.vehicle_step` (or ``vehicle_outputs``) and the
outputs the interfaces need beside the step's own, so that no interface recomputes them.

The body has no suspension: its pitch, roll and height are the road's under the four
tyres (docs/reference/equations.md, road heights), in ISO axes like ``pitch_rate_dps``
and ``roll_rate_dps``. ``engine_running`` is the engine mode of the row's state.
"""

from ._jit import jit_inline
from .params import P
from .physics import road
from .signals import ENGINE_RUNNING, S, U, Y
from .vehicle import vehicle_outputs, vehicle_step


@jit_inline
def pose_outputs(p, x, u, y):
    """pitch [rad] (nose down +, = minus the grade), roll [rad] (right side down +), the
    CoG's road height [m] and the engine-running flag of state ``x`` under inputs ``u``."""
    z_fr, z_fl, z_rr, z_rl = u[U.Z_FR], u[U.Z_FL], u[U.Z_RR], u[U.Z_RL]
    y[Y.PITCH_DEG] = -road.grade_angle(z_fr, z_fl, z_rr, z_rl, p[P.WHEELBASE])
    y[Y.ROLL_DEG] = road.bank_angle(z_fr, z_fl, z_rr, z_rl, p[P.TRACK_F], p[P.TRACK_R])
    y[Y.Z_M] = road.cg_height(z_fr, z_fl, z_rr, z_rl, p[P.CG_A], p[P.CG_B])
    y[Y.ENGINE_RUNNING] = 1.0 if x[S.ENGINE_MODE] == ENGINE_RUNNING else 0.0


@jit_inline
def model_step(p, tab, x0, x, u, dt, y):
    """Advance ``x`` by one step ``dt``; ``y`` gets every output of the current row."""
    pose_outputs(p, x, u, y)  # of the row's state, before the step advances it
    vehicle_step(p, tab, x0, x, u, dt, y)


@jit_inline
def model_outputs(p, tab, x0, x, u, dt, y):
    """Every output of state ``x`` under inputs ``u``, leaving ``x`` as it is."""
    pose_outputs(p, x, u, y)
    vehicle_outputs(p, tab, x0, x, u, dt, y)
