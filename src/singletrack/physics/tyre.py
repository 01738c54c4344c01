"""Tyres: slip kinematics, Magic Formula, friction ellipse, aligning torque.
docs/reference/equations.md#slip-angles, #tyre-force, #aligning-torques.

Angles in rad, forces in N. Sign: alpha > 0 gives F_y > 0 (to the left), the
report's convention (-alpha of ISO 8855).
"""

import math

from .._jit import jit


@jit
def front_patch_velocity(vx, vy, yaw_rate, a, delta):
    """Velocity of the front contact patch in the front wheel's frame [m/s]."""
    vy_axle = vy + a * yaw_rate
    c = math.cos(delta)
    s = math.sin(delta)
    return vx * c + vy_axle * s, -vx * s + vy_axle * c


@jit
def rear_patch_velocity(vx, vy, yaw_rate, b):
    """Velocity of the rear contact patch in the body frame [m/s]."""
    return vx, vy - b * yaw_rate


@jit
def slip_angle_exact(vx_tyre, vy_tyre):
    """alpha = -atan2(v_y,tyre, |v_x,tyre|): valid forwards, backwards and at rest."""
    return -math.atan2(vy_tyre, abs(vx_tyre))


@jit
def patch_speed_floor(cornering_stiffness, dt, mass, yaw_inertia, lever):
    """Smallest |v_x,tyre| [m/s] the slip angle divides by: C_alpha dt (1/m + l^2/J_z).

    Near a patch at rest (a car spinning about that axle) alpha = -atan2(v_y, |v_x|) jumps
    between +-90 deg with the sign of a tiny v_y, and the side force flips by 2 D every
    step. Below this speed the force acts like the linear tyre C_alpha v_y / v_floor, which
    with explicit Euler removes the patch's sideways sliding in about one step (no
    overshoot); above it, which is all of ordinary driving, alpha is exact.
    """
    return cornering_stiffness * dt * (1.0 / mass + lever * lever / yaw_inertia)


@jit
def slip_angle_floored(vx_tyre, vy_tyre, v_floor):
    """alpha = -atan2(v_y,tyre, max(|v_x,tyre|, v_floor)) [rad] (docs/reference/equations.md#slip-angles, see
    patch_speed_floor)."""
    vx = abs(vx_tyre)
    return -math.atan2(vy_tyre, vx if vx > v_floor else v_floor)


@jit
def velocity_floor(speed, floor_min, floor_end):
    """The report's low-speed floor for the slip division (eq. 3-1 reconstruction):
    u_eff = u_min (u_end / u_min)^(|u| / u_end) below u_end, |u| above."""
    s = abs(speed)
    if s >= floor_end:
        return s
    return floor_min * (floor_end / floor_min) ** (s / floor_end)


@jit
def slip_angles_small(vx, vy, yaw_rate, a, b, delta, u_eff):
    """Report eq. 1-28, 1-29 with the reverse-gear correction sign(u) * delta:
    alpha_1 = sign(u) delta - (v + a r)/u_eff, alpha_2 = -(v - b r)/u_eff."""
    sgn = 1.0 if vx >= 0.0 else -1.0
    return sgn * delta - (vy + a * yaw_rate) / u_eff, -(vy - b * yaw_rate) / u_eff


@jit
def magic_formula(alpha, b, c, d, e):
    """F_y = D sin(C atan(B alpha - E (B alpha - atan(B alpha)))) (eq. 1-30).

    Returns (F_y, phi) with phi = C atan(...), the inner angle: phi = pi/2 at the peak.
    """
    x = b * alpha
    phi = c * math.atan(x - e * (x - math.atan(x)))
    return d * math.sin(phi), phi


@jit
def ellipse_lateral_capacity(mu_fz, fx):
    """D_y = sqrt((mu F_z)^2 - F_x^2) [N]: what the friction ellipse leaves the
    lateral force once the longitudinal force has taken its share."""
    r = mu_fz * mu_fz - fx * fx
    return math.sqrt(r) if r > 0.0 else 0.0


@jit
def sliding_force(mu_fz, v_long, v_lat):
    """Force of a locked (sliding) axle [N]: mu F_z against the patch's sliding
    velocity. At rest returns (0, 0); static friction is handled by the stop logic."""
    speed = math.sqrt(v_long * v_long + v_lat * v_lat)
    if speed < 1e-9:
        return 0.0, 0.0
    return -mu_fz * v_long / speed, -mu_fz * v_lat / speed


@jit
def pneumatic_trail(trail0, phi, falloff):
    """t_p [m]: ``trail0`` at small slip; with ``falloff`` it shrinks as
    cos(phi), reaching 0 at the Magic Formula's peak (phi = pi/2) and staying 0 beyond."""
    if not falloff:
        return trail0
    c = math.cos(phi)
    return trail0 * c if c > 0.0 else 0.0


@jit
def self_aligning_torque(trail, fy):
    """M_z1 = -t_p F_y1 [N m] (ISO z up: negative in a left turn)."""
    return -trail * fy


@jit
def steering_wheel_torque(aligning_torque, mechanical_trail, fy, steering_ratio):
    """(M_z1 - t_m F_y1) / steering ratio [N m] on the rim, + counter-clockwise."""
    return (aligning_torque - mechanical_trail * fy) / steering_ratio
