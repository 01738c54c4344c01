"""Road phases (both models): grade, bank and the body's pose on the road under the four
tyres with its filtered rates, the road friction under each axle, and the axle loads
from the previous step's a_x (longitudinal load transfer, aero lift and pitch moment) and
the lateral load transfer from the previous step's side force.

docs/reference/inputs-outputs.md#inputs, #outputs; docs/reference/equations.md#brakes (axle
loads); docs/model.md "Road friction per axle", "Limit balance". SI units: rad, m, N.
"""

from .._jit import jit_phase
from ..params import P
from ..physics import brakes, load_transfer, resistance, road
from ..records import AxleFriction, AxleLoads, Road, RoadFilters, RoadPose
from ..signals import S, U


@jit_phase
def road_phase(p, src, u, dt) -> Road:
    """Grade, bank, the body's pose and the filtered road motion (docs/reference/inputs-outputs.md#inputs,
    #outputs).

    The body has no suspension: its pitch, roll and height are the road's under the four
    tyres, in ISO axes like the rates: pitch = -grade (nose down +), roll = bank (right side
    down +), the CoG's road height; the filters are the six filter states after this step."""
    z_fr = u[U.Z_FR]
    z_fl = u[U.Z_FL]
    z_rr = u[U.Z_RR]
    z_rl = u[U.Z_RL]
    grade = road.grade_angle(z_fr, z_fl, z_rr, z_rl, p[P.WHEELBASE])
    bank = road.bank_angle(z_fr, z_fl, z_rr, z_rl, p[P.TRACK_F], p[P.TRACK_R])
    z_cg = road.cg_height(z_fr, z_fl, z_rr, z_rl, p[P.CG_A], p[P.CG_B])
    if src[S.ROAD_INIT] < 0.5:
        f0 = RoadFilters(z_m=z_cg, dz_mps=0.0, pitch_rad=-grade, dpitch_radps=0.0, roll_rad=bank, droll_radps=0.0)
    else:
        f0 = RoadFilters(
            z_m=src[S.ZCG_F],
            dz_mps=src[S.DZCG_F],
            pitch_rad=src[S.PITCH_F],
            dpitch_radps=src[S.DPITCH_F],
            roll_rad=src[S.ROLL_F],
            droll_radps=src[S.DROLL_F],
        )
    tau = road.filter_time_constant(dt)
    heave = road.filtered_derivatives(z_cg, f0.z_m, f0.dz_mps, tau, dt)
    pitch = road.filtered_derivatives(-grade, f0.pitch_rad, f0.dpitch_radps, tau, dt)
    roll = road.filtered_derivatives(bank, f0.roll_rad, f0.droll_radps, tau, dt)
    pose = RoadPose(
        pitch_rad=-grade,
        roll_rad=bank,
        z_cg_m=z_cg,
        vz_mps=heave.rate,
        az_mps2=heave.acceleration,
        pitch_rate_radps=pitch.rate,
        pitch_acc_radps2=pitch.acceleration,
        roll_rate_radps=roll.rate,
        roll_acc_radps2=roll.acceleration,
    )
    filters = RoadFilters(
        z_m=heave.value,
        dz_mps=heave.derivative,
        pitch_rad=pitch.value,
        dpitch_radps=pitch.derivative,
        roll_rad=roll.value,
        droll_radps=roll.derivative,
    )
    return Road(grade_rad=grade, bank_rad=bank, pose=pose, filters=filters)


@jit_phase
def road_friction_phase(p, u) -> AxleFriction:
    """The road friction under each axle this step: the cockpit inputs
    road_friction_front / road_friction_rear, or the vehicle's where they are 0
    (docs/model.md "Road friction per axle")."""
    mu = p[P.MU]
    front = road.axle_friction(u[U.ROAD_FRICTION_FRONT], mu)
    return AxleFriction(mu_front=front, mu_rear=road.axle_friction(u[U.ROAD_FRICTION_REAR], mu))


@jit_phase
def loads_phase(p, vx, ax_prev, grade, bank, report) -> AxleLoads:
    """Axle loads from the previous step's a_x and the aero drag (docs/reference/equations.md#brakes);
    ``report``: the report's model, without grade, bank, lift and pitch moment in the loads."""
    rho = p[P.AIR_DENSITY]
    area = p[P.FRONTAL_AREA]
    lift = resistance.aero_lift(rho, area, p[P.CZ], vx)
    drag = resistance.aero_drag(rho, area, p[P.CX], vx)
    mass = p[P.MASS]
    g = p[P.GRAVITY]
    a = p[P.CG_A]
    b = p[P.CG_B]
    if not report:
        pitch_moment = resistance.aero_pitch_moment(rho, area, p[P.WHEELBASE], p[P.CMY], vx)
        fz1, fz2 = brakes.axle_loads(mass, g, a, b, p[P.CG_H], ax_prev, grade, bank, lift, pitch_moment)
    else:
        fz1, fz2 = brakes.axle_loads(mass, g, a, b, p[P.CG_H], ax_prev, 0.0, 0.0, 0.0, 0.0)
    return AxleLoads(fz_front_n=max(fz1, 0.0), fz_rear_n=max(fz2, 0.0), drag_n=drag)


@jit_phase
def lateral_transfers(p, fy_prev):
    """(Delta F_z front, rear) [N] from the tyres' side force of the previous step, as the
    longitudinal transfer uses the previous a_x (physics/load_transfer.py, docs/model.md
    "Limit balance")."""
    h = p[P.CG_H]
    share = p[P.ROLL_SHARE_F]
    d1 = load_transfer.axle_transfer(fy_prev, h, share, p[P.TRACK_F])
    d2 = load_transfer.axle_transfer(fy_prev, h, 1.0 - share, p[P.TRACK_R])
    return d1, d2
