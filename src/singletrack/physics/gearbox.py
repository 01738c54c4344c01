"""Gearbox: ratios, torque and speed through it, guards and the automatic shift map.

docs/reference/equations.md#gearbox, eq. 1-2 ... 1-8. Ratios are signed (reverse negative), i = omega_in / omega_out.
"""

from .._jit import jit

#: Reverse (forward) engages only below this forward (backward) speed [m/s].
DIRECTION_GUARD_SPEED = 1.0


@jit
def output_torque(torque_in, ratio, eta, both_ways):
    """T_act [N m] at the gearbox output, eq. 1-6 ... 1-8: T_act = eta * i_g * T_in.

    With ``both_ways`` the losses always oppose the power flow: the torque is
    divided by eta when the wheels drive the engine (T_in < 0).
    """
    if both_ways and torque_in < 0.0:
        return ratio * torque_in / eta
    return eta * ratio * torque_in


@jit
def input_speed(omega_out, ratio):
    """omega_in = i_g * omega_out [rad/s] (eq. 1-7 inverted)."""
    return omega_out * ratio


@jit
def gear_admissible(gear, vx, input_speed_abs, omega_max):
    """Gear guards: reverse only below 1 m/s forward, forward only below 1 m/s
    backward, and no gear that would drive the engine above omega_max."""
    if gear == 0:
        return True
    if gear < 0 and vx > DIRECTION_GUARD_SPEED:
        return False
    if gear > 0 and vx < -DIRECTION_GUARD_SPEED:
        return False
    return input_speed_abs <= omega_max


@jit
def shift_speeds(throttle, up_light, up_full, down_light, down_full):
    """Upshift and downshift engine speeds [rad/s] of the shift map, linear in throttle."""
    return (up_light + throttle * (up_full - up_light), down_light + throttle * (down_full - down_light))


@jit
def downshift_allowed(omega_in_now, omega_in_down, omega_up, omega_down, omega_max):
    """The shift map allows the next lower gear: the engine is below the downshift speed, and
    the lower gear lands below the upshift speed (hysteresis) and the maximum speed."""
    return omega_in_now < omega_down and omega_in_down < omega_up and omega_in_down <= omega_max


@jit
def input_torque_for(torque_out, ratio, eta, both_ways):
    """Gearbox input torque [N m] that gives ``torque_out`` at the output: the
    inverse of :func:`output_torque` (the engine drives when the result is > 0)."""
    t_drive = torque_out / (eta * ratio)
    if t_drive >= 0.0 or not both_ways:
        return t_drive
    return torque_out * eta / ratio


@jit
def automatic_gear_choice(gear, highest, omega_in_now, omega_in_up, omega_in_down, omega_up, omega_down, omega_max):
    """Next gear of the automatic gearbox (1 ... highest) from the shift map.

    ``omega_in_*`` are engine-side speeds in the current, next higher and next
    lower gear. Hysteresis: a downshift needs the lower gear to stay below the
    upshift speed, and no shift may over-rev the engine.
    """
    if gear < 1:
        return 1
    if gear > highest:
        if omega_in_down <= omega_max:
            return gear - 1
        return gear
    if gear < highest and omega_in_now > omega_up:
        return gear + 1
    if gear > 1 and downshift_allowed(omega_in_now, omega_in_down, omega_up, omega_down, omega_max):
        return gear - 1
    return gear
