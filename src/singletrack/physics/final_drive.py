"""Final drive and the driven axle's traction. docs/reference/equations.md#final-drive, eq. 1-9 ... 1-11."""

from .._jit import jit


@jit
def wheel_torque(torque_act, final_ratio):
    """T_wheel = i_fd * T_act [N m] (eq. 1-9)."""
    return final_ratio * torque_act


@jit
def traction_force(torque_wheel, radius):
    """F_trac = T_wheel / r_dyn [N] (eq. 1-11)."""
    return torque_wheel / radius


@jit
def wheel_speed(vx, radius):
    """omega_wheel = u / r_dyn [rad/s] while the tyre grips (eq. 1-10)."""
    return vx / radius


@jit
def apparent_mass(mass, wheel_inertia_total, engine_inertia, total_ratio, radius, clutch_locked):
    """m_app = m + J_w / r^2 (+ J_e (i_g i_fd)^2 / r^2 with the clutch locked) [kg]."""
    m = mass + wheel_inertia_total / (radius * radius)
    if clutch_locked:
        m += engine_inertia * total_ratio * total_ratio / (radius * radius)
    return m


@jit
def traction_limit(mu, fz_driven):
    """Largest longitudinal force the driven axle passes, mu * F_z [N]."""
    return mu * fz_driven


@jit
def traction_capacity(limit, brake_force, brake_direction, drive_direction):
    """Traction force the driven axle can still pass [N] (docs/reference/equations.md#final-drive, #brakes).

    mu F_z less the axle's brake force when that pulls the same way as the drive (a car
    rolling against the gear it is in, or braking with engine drag): at the tyre the two add
    up, and together they may not exceed the friction limit.
    """
    if brake_direction * drive_direction > 0.0:
        rest = limit - brake_force
        return rest if rest > 0.0 else 0.0
    return limit
