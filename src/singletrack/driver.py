"""Speed-holding driver for scenario files (``target_speed_mps``).

A PI controller on the longitudinal speed that sets throttle and brake; it sits
outside the car (it only produces cockpit inputs) and keeps its integral in a
state of its own.
"""

from ._jit import jit

#: Throttle per m/s of speed error, and per m s of integrated error.
THROTTLE_GAIN = 0.4
THROTTLE_INTEGRAL_GAIN = 0.08
#: Brake per m/s of overspeed beyond the dead band.
BRAKE_GAIN = 0.15
BRAKE_DEAD_BAND_MPS = 0.3
INTEGRAL_LIMIT = 12.5


@jit
def speed_hold(target_speed, vx, integral, dt):
    """(throttle, brake, integral_next) that drive |vx| towards ``target_speed`` [m/s].

    The target is a speed magnitude; the direction comes from the gear.
    """
    error = target_speed - abs(vx)
    integral_next = integral + error * dt
    if integral_next > INTEGRAL_LIMIT:
        integral_next = INTEGRAL_LIMIT
    elif integral_next < 0.0:
        integral_next = 0.0
    throttle = THROTTLE_GAIN * error + THROTTLE_INTEGRAL_GAIN * integral_next
    if throttle < 0.0:
        throttle = 0.0
    elif throttle > 1.0:
        throttle = 1.0
    brake = 0.0
    if error < -BRAKE_DEAD_BAND_MPS:
        brake = BRAKE_GAIN * (-error - BRAKE_DEAD_BAND_MPS)
        if brake > 1.0:
            brake = 1.0
        throttle = 0.0
    if target_speed <= 0.0 and abs(vx) < 0.5:
        brake = 1.0
        throttle = 0.0
    return throttle, brake, integral_next
