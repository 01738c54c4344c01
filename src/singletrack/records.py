"""The named results that pass between the phases of a step (:mod:`singletrack.models`).

Each record is a ``typing.NamedTuple``: numba compiles it as a plain tuple (no cost in the
step), and mypy checks every construction, so a new field shows each place that must give
it. Fields are named as the quantities they carry, with their SI units: ``_n`` newton,
``_nm`` newton metre, ``_mps`` m/s, ``_mps2`` m/s^2, ``_radps`` rad/s, ``_radps2`` rad/s^2,
``_rad`` radian, ``_m`` metre, ``_s`` second; slips, friction coefficients and the 0..1
factors of the driver aids have none. Front is axle 1, rear axle 2 (docs/model.md).

numba types a record by its fields' values, and two records of one class unify only when
their fields have the same types: a phase that returns a record from several branches
gives each field one type (0.0 for a float, not 0). Compiled code depends on this module,
so it names ``_jit`` for the cache's digest (``singletrack._jit.source_digest`` reads the
modules that do).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class FilteredSignal(NamedTuple):
    """A sampled signal through the road filters: its rate and acceleration, and the two
    filter states after the step (physics/road.py), in the signal's units per s and s^2."""

    rate: float
    acceleration: float
    value: float
    derivative: float


class PerAxle(NamedTuple):
    """One quantity of each axle, in the unit its name says where it is made (e.g. the
    friction limits mu F_z [N], the measured slips)."""

    front: float
    rear: float


class TransientForce(NamedTuple):
    """An axle's transient side force: of the step, and after it (the next state)."""

    fy_n: float
    fy_end_n: float


class Kinematics(NamedTuple):
    """The body's velocities at the step's start and the road wheel angle."""

    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float
    delta_rad: float


class AxleLoads(NamedTuple):
    """Normal load of each axle (longitudinal transfer from the previous a_x) and the aero drag."""

    fz_front_n: float
    fz_rear_n: float
    drag_n: float


class AxleFriction(NamedTuple):
    """The road friction coefficient under each axle this step."""

    mu_front: float
    mu_rear: float


class RoadPose(NamedTuple):
    """The body's pose on the road (no suspension) and its filtered rates, ISO axes."""

    pitch_rad: float
    roll_rad: float
    z_cg_m: float
    vz_mps: float
    az_mps2: float
    pitch_rate_radps: float
    pitch_acc_radps2: float
    roll_rate_radps: float
    roll_acc_radps2: float


class RoadFilters(NamedTuple):
    """The road-motion filter states after the step (values and derivatives)."""

    z_m: float
    dz_mps: float
    pitch_rad: float
    dpitch_radps: float
    roll_rad: float
    droll_radps: float


class Road(NamedTuple):
    """What the road phase gives: grade and bank under the tyres, the pose, the filters."""

    grade_rad: float
    bank_rad: float
    pose: RoadPose
    filters: RoadFilters


class Gearbox(NamedTuple):
    """Gear, clutch and engine modes after the step-boundary events."""

    gear: int
    clutch_mode: int
    engine_mode: int
    automatic: bool
    shift_interrupted: bool


class Boundary(NamedTuple):
    """What every step does first (:func:`models.events.boundary_phase`)."""

    src: np.ndarray
    reset: bool
    gearbox: Gearbox
    crank_time_s: float
    shift_timer_s: float
    road: Road
    kin: Kinematics
    loads: AxleLoads


class Accelerations(NamedTuple):
    """The body's accelerations of the step: a_x along its x, v' and r'."""

    ax_mps2: float
    vy_dot_mps2: float
    r_dot_radps2: float


class TyreForces(NamedTuple):
    """Axle forces of the step: front in its wheel frame, its body-frame lateral part, rear, loads."""

    fx_front_n: float
    fx_rear_n: float
    fy_front_n: float
    fy_front_body_n: float
    fy_rear_n: float
    fz_front_n: float
    fz_rear_n: float


class Meters(NamedTuple):
    """The powertrain columns of the outputs row."""

    wheel_speed_radps: float
    engine_speed_radps: float
    engine_torque_nm: float
    brake_force_n: float
    gear: int
    clutch_mode: int


class WheelMeters(NamedTuple):
    """The wheel model's powertrain results for its outputs row (the wheel speed shown is the
    driven wheel's at the step's start)."""

    brake_force_n: float
    gear: int
    clutch_mode: int
    engine_torque_nm: float
    clutch_capacity_nm: float


class EngineState(NamedTuple):
    """The powertrain part of the next state."""

    engine_speed_radps: float
    engine_mode: int
    crank_time_s: float
    gear: int
    clutch_mode: int
    shift_timer_s: float


class StepFlags(NamedTuple):
    """Held at rest (stiction), a_x for the next load transfer, key and reset button."""

    stuck: bool
    ax_mps2: float
    key: bool
    reset: bool


class Aids(NamedTuple):
    """Driver-aid states after the step: ABS brake factors, TCS engine factor and brake pressure."""

    abs_front: float
    abs_rear: float
    tcs: float
    tcs_brake: float


class WheelStep(NamedTuple):
    """One wheel's backward-Euler step (physics/wheels.py): spin, transient slip kappa',
    whether it is held at 0, the friction torque acting."""

    omega_radps: float
    kappa: float
    locked: bool
    friction_nm: float


class WheelSlip(NamedTuple):
    """One axle's wheel and slip state: spin, transient slip kappa', the slip the tyre sees, F_x."""

    omega_radps: float
    kappa: float
    kappa_eff: float
    fx_n: float


class Axle(NamedTuple):
    """One axle as its wheel step sees it: 0 front / 1 rear, load and lateral load transfer
    (one tyre carries F_z / 2 + Delta F_z, the other F_z / 2 - Delta F_z), patch speed, tan of
    the slip angle, friction torque capacity of the wheels, road friction."""

    i_axle: int
    fz_n: float
    dfz_n: float
    v_cx_mps: float
    tan_alpha: float
    t_friction_nm: float
    mu: float


class AxleStep(NamedTuple):
    """One axle's wheel and tyre after the step (M_z is 0 on the rear: it is in no equation)."""

    omega_radps: float
    kappa: float
    kappa_eff: float
    fx_n: float
    fy_n: float
    mz_nm: float


class DrivenAxle(NamedTuple):
    """The driven axle after the step, with the engine speed and clutch mode it leaves."""

    axle: AxleStep
    engine_speed_radps: float
    clutch_mode: int


class LockedStep(NamedTuple):
    """The driven axle's step with the clutch locked (``driven``), whether the clutch ``holds``
    it, and if not what follows: the engine, off, ``engine_stops`` (a standing engine's step),
    else the clutch slips at ``t_cl_nm`` [N m]."""

    driven: DrivenAxle
    holds: bool
    engine_stops: bool
    t_cl_nm: float


class Axles(NamedTuple):
    """Both axles after the step, the engine speed and clutch mode, and each axle's secant
    relaxation length of the step."""

    front: AxleStep
    rear: AxleStep
    engine_speed_radps: float
    clutch_mode: int
    sigma_kappa_front_m: float
    sigma_kappa_rear_m: float


class PatchVelocities(NamedTuple):
    """Each axle's contact-patch velocity in its wheel's frame, along and across it."""

    front_x_mps: float
    front_y_mps: float
    rear_x_mps: float
    rear_y_mps: float


class SlipAngles(NamedTuple):
    """The wheel model's slip angles (tangents), patch speeds along x and their floored sizes."""

    tan_alpha_front: float
    tan_alpha_rear: float
    v_cx_front_mps: float
    v_cx_rear_mps: float
    v_eff_front_mps: float
    v_eff_rear_mps: float


class EngineLink(NamedTuple):
    """The engine the driven axle is joined to: its torque, the clutch's capacity, the speed
    the clutch sees, whether the engine is off, and whether it drives through a torque
    converter with its lock-up open this step (then the capacity is not used)."""

    torque_nm: float
    clutch_capacity_nm: float
    speed_radps: float
    off: bool
    converter: bool


class Powertrain(NamedTuple):
    """The engine and clutch at the step's start (:func:`models.powertrain.wheel_engine_phase`)."""

    link: EngineLink
    governor_at_limit: bool
    clutch_mode: int
    gear_joined: int
    shift_ends: bool
    torque_shown_nm: float


class FrictionTorques(NamedTuple):
    """Friction torque capacity of each axle's wheels and the brake force shown."""

    front_nm: float
    rear_nm: float
    brake_force_n: float


class Drivetrain(NamedTuple):
    """What the rest hold needs of the driveline."""

    gear: int
    clutch_mode: int
    clutch_capacity_nm: float
    engine_off: bool


class LateralMotion(NamedTuple):
    """Lateral and yaw motion of the step and the lateral forces it implies."""

    vy_dot_mps2: float
    r_dot_radps2: float
    vy_mps: float
    yaw_rate_radps: float
    fy_front_n: float
    fy_front_body_n: float
    fy_rear_n: float


class BodyMotion(NamedTuple):
    """The body's new velocities and its accelerations of the step."""

    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float
    ax_mps2: float
    vy_dot_mps2: float
    r_dot_radps2: float


class WheelSpin(NamedTuple):
    """Both wheels' spin and slips and the engine speed after the step."""

    omega_front_radps: float
    kappa_front: float
    kappa_eff_front: float
    omega_rear_radps: float
    kappa_rear: float
    kappa_eff_rear: float
    engine_speed_radps: float


class RestHold(NamedTuple):
    """The rest hold's verdict: held, the forces of the step, the static forces the tyres keep
    at rest, and the share of the step still moving."""

    held: bool
    fx_front_n: float
    fy_front_n: float
    fx_rear_n: float
    fx_front_rest_n: float
    fx_rear_rest_n: float
    moving: float


class BodyStep(NamedTuple):
    """The body phase's results (:func:`models.body.wheel_body_phase`)."""

    motion: BodyMotion
    forces: TyreForces
    spin: WheelSpin
    fx_kept_front_n: float
    fx_kept_rear_n: float


class BrakeForces(NamedTuple):
    """The report's brake forces per axle, saturated at mu F_z, and whether each locks."""

    front_n: float
    rear_n: float
    locked_front: bool
    locked_rear: bool


class PatchSlip(NamedTuple):
    """The report's small-angle slip angles and the patch velocities."""

    alpha_front_rad: float
    alpha_rear_rad: float
    v_front_x_mps: float
    v_front_y_mps: float
    v_rear_x_mps: float
    v_rear_y_mps: float


class FrictionCapacity(NamedTuple):
    """The report's static friction along x (rolling resistance, each axle) and the sliding
    forces of locked axles."""

    roll_n: float
    front_n: float
    rear_n: float
    slide_front_x_n: float
    slide_front_y_n: float
    slide_rear_x_n: float
    slide_rear_y_n: float


class Longitudinal(NamedTuple):
    """The report's longitudinal motion with stiction: u', the new u, held, the friction force."""

    udot_mps2: float
    vx_mps: float
    stuck: bool
    friction_n: float
