"""Brake phases: the thesis model's brake forces saturated per axle at mu F_z, and the
wheel model's friction torques (service brake times the ABS factor, handbrake, the
traction control's brake, rolling resistance) that oppose the wheels' spin.

docs/reference/equations.md#brakes; docs/model.md "Brakes as torques". Forces in N,
torques in N m, pressures 0..1 of full line pressure.
"""

from .._jit import jit_phase
from ..params import P
from ..physics import brakes, resistance
from ..records import BrakeForces, FrictionTorques
from ..signals import S, U


@jit_phase
def brakes_phase(p, u, fz1, fz2, limits) -> BrakeForces:
    """Service brake and handbrake, saturated per axle at ``limits`` = (mu1 F_z1, mu2 F_z2)
    (docs/reference/equations.md#brakes)."""
    brake_pedal = u[U.BRAKE_PEDAL]
    demand1 = brakes.service_brake_demand(p[P.BRAKE_F], fz1, brake_pedal)
    demand2 = brakes.service_brake_demand(p[P.BRAKE_R], fz2, brake_pedal) + brakes.handbrake_demand(
        p[P.HANDBRAKE], fz2, u[U.HANDBRAKE]
    )
    fb1, locked1 = brakes.saturate(demand1, limits.front)
    fb2, locked2 = brakes.saturate(demand2, limits.rear)
    return BrakeForces(
        front_n=fb1, rear_n=fb2, locked_front=locked1 and demand1 > 0.0, locked_rear=locked2 and demand2 > 0.0
    )


@jit_phase
def service_torques(p, fz1, fz2, pressure):
    """Each axle's service-brake torque [N m] at ``pressure`` (0..1 of full line pressure:
    the pedal, or the TCS's share): T_max * pressure from the vehicle file's brake torques,
    or, for a file without them, the report's rule mu_b F_z * pressure * r (docs/model.md,
    "Brakes as torques")."""
    if p[P.BRAKE_TORQUE_F] > 0.0:
        return (
            brakes.service_brake_torque(p[P.BRAKE_TORQUE_F], pressure),
            brakes.service_brake_torque(p[P.BRAKE_TORQUE_R], pressure),
        )
    r = p[P.WHEEL_RADIUS]
    return (
        brakes.service_brake_demand(p[P.BRAKE_F], fz1, pressure) * r,
        brakes.service_brake_demand(p[P.BRAKE_R], fz2, pressure) * r,
    )


@jit_phase
def friction_torques(p, u, src, fz1, fz2, vx) -> FrictionTorques:
    """Friction torque capacity of each axle's wheels [N m]: service brake (times the ABS
    factor), handbrake (rear), the traction control's brake on the driven axle (the same
    axle capacity at the TCS's pressure) and rolling resistance; and the brake force shown
    [N]. All pass through the wheels' friction torque, which opposes their spin and never
    does positive work."""
    r = p[P.WHEEL_RADIUS]
    sb1, sb2 = service_torques(p, fz1, fz2, u[U.BRAKE_PEDAL])
    tb1 = sb1 * src[S.ABS_FRONT]
    tb2 = sb2 * src[S.ABS_REAR]
    thb = brakes.handbrake_demand(p[P.HANDBRAKE], fz2, u[U.HANDBRAKE]) * r
    f_roll = resistance.rolling_coefficient(p[P.F0], p[P.K_ROLL], vx) * r
    t1 = tb1 + f_roll * fz1
    t2 = tb2 + thb + f_roll * fz2
    t_tcs = 0.0
    if src[S.TCS_BRAKE] > 0.0:
        tcs1, tcs2 = service_torques(p, fz1, fz2, src[S.TCS_BRAKE])
        if p[P.DRIVEN_REAR] > 0.5:
            t_tcs = tcs2
            t2 += t_tcs
        else:
            t_tcs = tcs1
            t1 += t_tcs
    return FrictionTorques(front_nm=t1, rear_nm=t2, brake_force_n=(tb1 + tb2 + thb + t_tcs) / r)
