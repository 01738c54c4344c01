"""Road phases (both models): grade, bank and the body's pose on the road under the four
tyres with its filtered rates, the road friction under each axle, and the axle loads
from the previous step's a_x (longitudinal load transfer, aero lift and pitch moment) and
the lateral load transfer from the previous step's side force.

docs/reference/inputs-outputs.md#inputs, #outputs; docs/reference/equations.md#brakes (axle
loads); docs/model.md "Road friction per axle", "Limit balance". SI units: rad, m, N.
"""

from .._jit import jit_inline
from ..params import P
from ..physics import brakes, load_transfer, resistance, road
from ..signals import S, U


@jit_inline
def road_phase(p, src, u, dt):
    """Grade, bank, the body's pose and the filtered road motion (docs/reference/inputs-outputs.md#inputs,
    #outputs): (grade, bank, road outputs, filters).

    The body has no suspension: its pitch, roll and height are the road's under the four
    tyres, in ISO axes like the rates. Road outputs = (pitch = -grade (nose down +), roll =
    bank (right side down +), the CoG's road height, vz, az, pitch_rate, pitch_acc, roll_rate,
    roll_acc); filters = the six filter states after this step."""
    z_fr = u[U.Z_FR]
    z_fl = u[U.Z_FL]
    z_rr = u[U.Z_RR]
    z_rl = u[U.Z_RL]
    grade = road.grade_angle(z_fr, z_fl, z_rr, z_rl, p[P.WHEELBASE])
    bank = road.bank_angle(z_fr, z_fl, z_rr, z_rl, p[P.TRACK_F], p[P.TRACK_R])
    z_cg = road.cg_height(z_fr, z_fl, z_rr, z_rl, p[P.CG_A], p[P.CG_B])
    if src[S.ROAD_INIT] < 0.5:
        zf0, dzf0, pf0, dpf0, rf0, drf0 = z_cg, 0.0, -grade, 0.0, bank, 0.0
    else:
        zf0, dzf0 = src[S.ZCG_F], src[S.DZCG_F]
        pf0, dpf0 = src[S.PITCH_F], src[S.DPITCH_F]
        rf0, drf0 = src[S.ROLL_F], src[S.DROLL_F]
    tau = road.filter_time_constant(dt)
    vz, az, zf, dzf = road.filtered_derivatives(z_cg, zf0, dzf0, tau, dt)
    pitch_rate, pitch_acc, pf, dpf = road.filtered_derivatives(-grade, pf0, dpf0, tau, dt)
    roll_rate, roll_acc, rf, drf = road.filtered_derivatives(bank, rf0, drf0, tau, dt)
    road_out = (-grade, bank, z_cg, vz, az, pitch_rate, pitch_acc, roll_rate, roll_acc)
    return grade, bank, road_out, (zf, dzf, pf, dpf, rf, drf)


@jit_inline
def road_friction_phase(p, u):
    """The road friction under each axle this step, (mu1, mu2): the cockpit inputs
    road_friction_front / road_friction_rear, or the vehicle's where they are 0
    (docs/model.md "Road friction per axle")."""
    mu = p[P.MU]
    return road.axle_friction(u[U.ROAD_FRICTION_FRONT], mu), road.axle_friction(u[U.ROAD_FRICTION_REAR], mu)


@jit_inline
def loads_phase(p, vx, ax_prev, grade, bank):
    """Axle loads from the previous step's a_x (docs/reference/equations.md#brakes): (fz1, fz2, aero drag)."""
    rho = p[P.AIR_DENSITY]
    area = p[P.FRONTAL_AREA]
    lift = resistance.aero_lift(rho, area, p[P.CZ], vx)
    drag = resistance.aero_drag(rho, area, p[P.CX], vx)
    mass = p[P.MASS]
    g = p[P.GRAVITY]
    a = p[P.CG_A]
    b = p[P.CG_B]
    if p[P.F_FULL_LOADS] > 0.5:
        pitch_moment = resistance.aero_pitch_moment(rho, area, p[P.WHEELBASE], p[P.CMY], vx)
        fz1, fz2 = brakes.axle_loads(mass, g, a, b, p[P.CG_H], ax_prev, grade, bank, lift, pitch_moment)
    else:
        fz1, fz2 = brakes.axle_loads(mass, g, a, b, p[P.CG_H], ax_prev, 0.0, 0.0, 0.0, 0.0)
    return max(fz1, 0.0), max(fz2, 0.0), drag


@jit_inline
def lateral_transfers(p, fy_prev):
    """(Delta F_z front, rear) [N] from the tyres' side force of the previous step, as the
    longitudinal transfer uses the previous a_x (physics/load_transfer.py, docs/model.md
    "Limit balance")."""
    h = p[P.CG_H]
    share = p[P.ROLL_SHARE_F]
    d1 = load_transfer.axle_transfer(fy_prev, h, share, p[P.TRACK_F])
    d2 = load_transfer.axle_transfer(fy_prev, h, 1.0 - share, p[P.TRACK_R])
    return d1, d2
