"""Lateral and yaw dynamics of the single-track body, low-speed blend.
docs/reference/equations.md#equations-of-motion, #zero-speed.

Equations of motion (eq. 1-32, 1-33): m (v' + u r) = F_y,front + F_y2 - m g sin(phi),
J_z r' = a F_y,front - b F_y2, with F_y,front = F_y1 cos(delta) + F_x1 sin(delta).
"""

import math

from .._jit import jit


@jit
def front_force_body(fx1, fy1, delta):
    """Front axle force in the body frame [N] from the wheel-frame forces."""
    c = math.cos(delta)
    s = math.sin(delta)
    return fx1 * c - fy1 * s, fx1 * s + fy1 * c


@jit
def lateral_rates(mass, yaw_inertia, a, b, vx, yaw_rate, fy_front_body, fy2, gravity_lateral):
    """v' [m/s^2] and r' [rad/s^2] of the dynamic single track (eq. 1-32, 1-33)."""
    vy_dot = (fy_front_body + fy2 - gravity_lateral) / mass - vx * yaw_rate
    r_dot = (a * fy_front_body - b * fy2) / yaw_inertia
    return vy_dot, r_dot


@jit
def yaw_moment(a, b, fy_front_body, fy2):
    """M_z = a (F_y1 cos d + F_x1 sin d) - b F_y2 [N m] (eq. 1-31, output 10)."""
    return a * fy_front_body - b * fy2


@jit
def kinematic_targets(vx, delta, wheelbase, b):
    """Kinematic single track: r_kin = u tan(delta) / L, v_kin = b r_kin (no tyre slip)."""
    r = vx * math.tan(delta) / wheelbase
    return b * r, r


@jit
def blend_weight(speed, v_kin, v_dyn):
    """w = smoothstep((|V| - v_kin) / (v_dyn - v_kin)): 0 kinematic, 1 dynamic."""
    t = (speed - v_kin) / (v_dyn - v_kin)
    if t <= 0.0:
        return 0.0
    if t >= 1.0:
        return 1.0
    return t * t * (3.0 - 2.0 * t)


@jit
def relax_rate(target, value, tau):
    """(x_kin - x) / tau: the kinematic part's first-order pull to its target."""
    return (target - value) / tau


@jit
def axle_forces_from_rates(mass, yaw_inertia, a, b, vx, yaw_rate, vy_dot, r_dot, gravity_lateral):
    """Lateral axle forces [N] (front in the body frame, rear) that give the rates v', r'.

    eq. 1-32, 1-33 solved for the forces: F_front + F_y2 = m (v' + u r) + m g sin(phi) and
    a F_front - b F_y2 = J_z r'. In the low-speed blend the body does not follow the tyre
    model alone, so the force outputs are the forces the motion actually implies.
    """
    total = mass * (vy_dot + vx * yaw_rate) + gravity_lateral
    L = a + b
    return (b * total + yaw_inertia * r_dot) / L, (a * total - yaw_inertia * r_dot) / L


@jit
def friction_limited_share(force_without, force_with, limit):
    """Largest s in [0, 1] such that |F(s)| <= limit on F(s) = F0 + s (F1 - F0) [-].

    The kinematic part's pull (x_kin - x)/tau of docs/reference/equations.md#zero-speed implies axle forces; scaling it
    by s keeps them within the axle's friction mu F_z, so a car sliding or spinning at
    walking pace is brought to rest at most as hard as its tyres can (no 4 g spike).
    """
    if abs(force_with) <= limit:
        return 1.0
    if abs(force_without) >= limit:
        return 0.0
    step = force_with - force_without
    bound = limit if step > 0.0 else -limit
    return (bound - force_without) / step
