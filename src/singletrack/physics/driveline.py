"""The torque and speed chain clutch -> gearbox -> final drive -> driven wheels, once.

Report eq. 1-6 ... 1-11: T_act = eta i_g T_in, T_wheel = i_fd T_act, F_trac = T_wheel / r;
speeds the other way, omega_in = u i_g i_fd / r. Ratios are signed (reverse negative).
"""

from .._jit import jit
from . import final_drive, gearbox


@jit
def traction_of_input_torque(torque_in, ratio, eta, both_ways, i_fd, radius):
    """Traction force at the driven axle [N] from the gearbox input torque [N m]
    (eq. 1-6 ... 1-11; with ``both_ways`` the losses oppose the power flow)."""
    return final_drive.traction_force(
        final_drive.wheel_torque(gearbox.output_torque(torque_in, ratio, eta, both_ways), i_fd), radius
    )


@jit
def input_torque_of_traction(force, ratio, eta, both_ways, i_fd, radius):
    """Gearbox input torque [N m] that gives the traction ``force`` [N] at the driven axle."""
    return gearbox.input_torque_for(force * radius / i_fd, ratio, eta, both_ways)


@jit
def wheel_to_engine(i_fd, radius):
    """Engine-side speed per m/s of road speed and per unit gear ratio [rad/m]."""
    return i_fd / radius


@jit
def input_speed(vx, to_engine, ratio):
    """Gearbox input speed [rad/s] that a road speed ``vx`` [m/s] imposes (eq. 1-7, 1-10)."""
    return vx * to_engine * ratio


@jit
def road_speed_of_input(omega_in, to_engine, ratio):
    """Road speed [m/s] of the driven wheels turning with the gearbox input at ``omega_in``."""
    return omega_in / to_engine / ratio


@jit
def reflected_engine_inertia(engine_inertia, total_ratio):
    """Engine inertia seen at the driven wheels through gear and final drive [kg m^2]."""
    return engine_inertia * total_ratio * total_ratio
