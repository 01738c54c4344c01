"""Clutch: pedal to torque capacity, slipping torque, lock and unlock. docs/reference/equations.md#clutch, eq. 1-1."""

from .._jit import jit

#: Static over kinetic friction: a locked clutch opens only above this times its capacity.
STATIC_FACTOR = 1.1


@jit
def capacity(clutch_pedal, max_torque):
    """Torque capacity [N m] = (1 - clutch_pedal) * T_cl,max (eq. 1-1 as a capacity)."""
    return (1.0 - clutch_pedal) * max_torque


@jit
def slipping_torque(cap, omega_engine, omega_input):
    """Torque through a slipping clutch [N m]: its capacity, towards the slower side."""
    d = omega_engine - omega_input
    if d > 0.0:
        return cap
    if d < 0.0:
        return -cap
    return 0.0


@jit
def thesis_torque(clutch_pedal, engine_torque):
    """Report eq. 1-1: T_cl = (1 - clutch_pedal) * T_eng (rigid, no slip)."""
    return (1.0 - clutch_pedal) * engine_torque


@jit
def stays_locked(torque_needed, cap):
    """A locked clutch holds while the torque it must carry is within STATIC_FACTOR * capacity."""
    return abs(torque_needed) <= STATIC_FACTOR * cap and cap > 0.0


@jit
def locks(slip_before, slip_after):
    """The slip speed changed sign (or reached zero) within the step: lock."""
    return slip_before * slip_after <= 0.0


@jit
def automatic_capacity(omega_e, locked, omega_idle, omega_launch, t_launch, max_torque):
    """Automatic clutch [N m]: closes with engine speed between just above idle
    and the launch speed, so a launch holds the engine near ``omega_launch`` at
    full throttle and a stopping car never stalls. Fully closed once locked."""
    omega_open = omega_idle * 1.1
    if omega_e <= omega_open:
        return 0.0
    if locked:
        return max_torque
    c = t_launch * (omega_e - omega_open) / (omega_launch - omega_open)
    return c if c < max_torque else max_torque
