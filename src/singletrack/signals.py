"""The one list of signals: cockpit inputs (docs/reference/inputs-outputs.md#inputs), outputs
(docs/reference/inputs-outputs.md#outputs), state.

Everything that names a signal (the CSV header, the result table, the UDP
packet layout, the FMU variables) is built from these tuples, so their order
and names are defined once. Index enums (``U``, ``Y``, ``S``) address the flat
float64 arrays the compiled core works on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING

RAD_TO_DEG = 180.0 / math.pi
RADPS_TO_RPM = 30.0 / math.pi


@dataclass(frozen=True)
class InputSignal:
    name: str
    lo: float
    hi: float
    discrete: bool
    unit: str
    doc: str
    #: 0 is allowed too, outside [lo, hi]: it stands for the vehicle file's value (old clients send 0).
    zero_is_vehicle_value: bool = False

    @property
    def range_text(self) -> str:
        """The allowed values in words, for one-line errors and the docs."""
        span = f"[{self.lo:g}, {self.hi:g}]"
        return f"0 (the vehicle's value) or {span}" if self.zero_is_vehicle_value else span


#: Road friction per axle, a cockpit input (docs/model.md "Road friction per axle"): 0 means the
#: vehicle file's environment.road_friction, else a value in this range.
ROAD_FRICTION_MIN = 0.01
ROAD_FRICTION_MAX = 1.5


@dataclass(frozen=True)
class OutputSignal:
    name: str
    si_unit: str
    edge_scale: float  # multiply the SI value by this to get the unit in the name
    doc: str


INPUTS: tuple[InputSignal, ...] = (
    InputSignal("contact_key", 0, 1, True, "1", "ignition; 0 = engine off"),
    InputSignal("reset_button", 0, 1, True, "1", "rising edge resets the vehicle"),
    InputSignal(
        "steering_wheel", -1, 1, False, "1", "normalised steering wheel; road wheel = value * max_road_wheel_angle"
    ),
    InputSignal("brake_pedal", 0, 1, False, "1", "service brake"),
    InputSignal("throttle_pedal", 0, 1, False, "1", "accelerator"),
    InputSignal("gear_type_switch", 0, 1, True, "1", "0 = manual, 1 = automatic"),
    InputSignal("automatic_gear", -1, 6, True, "1", "-1 = R, 0 = N, n = drive in gears 1..n"),
    InputSignal("manual_gear_stick", -1, 6, True, "1", "-1 = R, 0 = N, 1..6"),
    InputSignal("clutch_pedal", 0, 1, False, "1", "1 = pressed = clutch open"),
    InputSignal("handbrake", 0, 1, False, "1", "handbrake lever, rear axle"),
    InputSignal("z_fr", -1e4, 1e4, False, "m", "road height under the front right tyre"),
    InputSignal("z_fl", -1e4, 1e4, False, "m", "road height under the front left tyre"),
    InputSignal("z_rr", -1e4, 1e4, False, "m", "road height under the rear right tyre"),
    InputSignal("z_rl", -1e4, 1e4, False, "m", "road height under the rear left tyre"),
    InputSignal(
        "road_friction_front",
        ROAD_FRICTION_MIN,
        ROAD_FRICTION_MAX,
        False,
        "1",
        "road friction under the front tyres (their peak, not their stiffness); 0 = the vehicle's",
        zero_is_vehicle_value=True,
    ),
    InputSignal(
        "road_friction_rear",
        ROAD_FRICTION_MIN,
        ROAD_FRICTION_MAX,
        False,
        "1",
        "road friction under the rear tyres (their peak, not their stiffness); 0 = the vehicle's",
        zero_is_vehicle_value=True,
    ),
)

#: Inputs that must be whole numbers.
INTEGER_INPUTS = frozenset({"contact_key", "reset_button", "gear_type_switch", "automatic_gear", "manual_gear_stick"})

OUTPUTS: tuple[OutputSignal, ...] = (
    OutputSignal("time_s", "s", 1.0, "simulation time"),
    OutputSignal("steer_deg", "rad", RAD_TO_DEG, "road-wheel steering angle"),
    OutputSignal("vx_mps", "m/s", 1.0, "longitudinal velocity of the CoG, vehicle frame"),
    OutputSignal("vy_mps", "m/s", 1.0, "lateral velocity of the CoG, vehicle frame"),
    OutputSignal("vz_mps", "m/s", 1.0, "vertical velocity of the CoG (road following)"),
    OutputSignal("ax_mps2", "m/s^2", 1.0, "longitudinal acceleration u' - v r"),
    OutputSignal("ay_mps2", "m/s^2", 1.0, "lateral acceleration v' + u r"),
    OutputSignal("az_mps2", "m/s^2", 1.0, "vertical acceleration of the CoG"),
    OutputSignal("roll_rate_dps", "rad/s", RAD_TO_DEG, "roll rate from the road heights"),
    OutputSignal("pitch_rate_dps", "rad/s", RAD_TO_DEG, "pitch rate from the road heights (ISO, nose down +)"),
    OutputSignal("yaw_rate_dps", "rad/s", RAD_TO_DEG, "yaw rate"),
    OutputSignal("roll_acc_dps2", "rad/s^2", RAD_TO_DEG, "roll acceleration"),
    OutputSignal("pitch_acc_dps2", "rad/s^2", RAD_TO_DEG, "pitch acceleration"),
    OutputSignal("yaw_acc_dps2", "rad/s^2", RAD_TO_DEG, "yaw acceleration"),
    OutputSignal("wheel_speed_rpm", "rad/s", RADPS_TO_RPM, "driven-wheel speed, signed"),
    OutputSignal("engine_speed_rpm", "rad/s", RADPS_TO_RPM, "engine speed"),
    OutputSignal("engine_torque_nm", "N m", 1.0, "engine torque including drag"),
    OutputSignal("brake_force_n", "N", 1.0, "total brake force, service + handbrake + traction-control brake"),
    OutputSignal("yaw_moment_nm", "N m", 1.0, "yaw moment of the tyre forces about the CoG (eq. 1-31)"),
    OutputSignal("distance_m", "m", 1.0, "roll-out distance"),
    OutputSignal("front_aligning_torque_nm", "N m", 1.0, "front tyre self-aligning torque"),
    OutputSignal("x_m", "m", 1.0, "global x position"),
    OutputSignal("y_m", "m", 1.0, "global y position"),
    OutputSignal("heading_deg", "rad", RAD_TO_DEG, "heading psi, continuous (not wrapped)"),
    OutputSignal("gear", "1", 1.0, "gear engaged (-1, 0, 1..6)"),
    OutputSignal("clutch_state", "1", 1.0, "0 open/neutral, 1 slipping, 2 locked"),
    OutputSignal("alpha_front_deg", "rad", RAD_TO_DEG, "front slip angle"),
    OutputSignal("alpha_rear_deg", "rad", RAD_TO_DEG, "rear slip angle"),
    OutputSignal("beta_deg", "rad", RAD_TO_DEG, "body slip angle atan(v/|u|)"),
    OutputSignal("fx_front_n", "N", 1.0, "front axle longitudinal force, wheel frame"),
    OutputSignal("fx_rear_n", "N", 1.0, "rear axle longitudinal force"),
    OutputSignal("fy_front_n", "N", 1.0, "front axle lateral force, wheel frame"),
    OutputSignal("fy_rear_n", "N", 1.0, "rear axle lateral force"),
    OutputSignal("fz_front_n", "N", 1.0, "front axle normal load"),
    OutputSignal("fz_rear_n", "N", 1.0, "rear axle normal load"),
    OutputSignal("steering_torque_nm", "N m", 1.0, "steering-wheel feedback torque, + = counter-clockwise"),
    OutputSignal("wheel_speed_front_rpm", "rad/s", RADPS_TO_RPM, "front wheel spin speed, signed"),
    OutputSignal("wheel_speed_rear_rpm", "rad/s", RADPS_TO_RPM, "rear wheel spin speed, signed"),
    OutputSignal("slip_ratio_front", "1", 1.0, "front longitudinal slip kappa the tyre used (> 0 driving)"),
    OutputSignal("slip_ratio_rear", "1", 1.0, "rear longitudinal slip kappa the tyre used (> 0 driving)"),
    OutputSignal("abs_active", "1", 1.0, "1 while ABS modulates a brake"),
    OutputSignal("tcs_active", "1", 1.0, "1 while traction control cuts engine torque or brakes the driven wheels"),
    OutputSignal("pitch_deg", "rad", RAD_TO_DEG, "body pitch from the road heights (ISO, nose down +)"),
    OutputSignal("roll_deg", "rad", RAD_TO_DEG, "body roll from the road heights (ISO, right side down +)"),
    OutputSignal("z_m", "m", 1.0, "road height under the CoG (the body follows the road)"),
    OutputSignal("engine_running", "1", 1.0, "1 while the engine runs (0 off or cranking)"),
)

STATE_NAMES: tuple[str, ...] = (
    "step_count",  # number of steps taken; time = step_count * dt
    "vx",
    "vy",
    "yaw_rate",
    "heading",
    "x",
    "y",
    "distance",
    "engine_speed",  # rad/s
    "engine_mode",  # 0 off, 1 cranking, 2 running
    "crank_time",  # s since the starter engaged
    "gear",  # gear engaged
    "clutch_mode",  # 0 open, 1 slipping, 2 locked, 3 locked with the driven tyres spinning
    "stuck",  # 1 = held at rest by static friction
    "ax_prev",  # a_x of the previous step, for the load transfer (docs/reference/equations.md#brakes)
    "key_prev",
    "reset_prev",
    "shift_timer",  # s left of an automatic shift's torque interruption
    "road_init",  # 0 until the first road heights have been seen
    "zcg_f",
    "dzcg_f",
    "pitch_f",
    "dpitch_f",
    "roll_f",
    "droll_f",
    "omega_front",  # wheel spin speed of the front axle [rad/s]
    "omega_rear",
    "kappa_front",  # transient longitudinal slip kappa' of the front axle
    "kappa_rear",
    "keff_front",  # slip the tyre formula used in the last step (with low-speed damping)
    "keff_rear",
    "fx_front",  # longitudinal tyre force of the last step [N] (secant stiffness)
    "fx_rear",
    "abs_front",  # ABS brake-torque factor 0..1
    "abs_rear",
    "tcs",  # traction-control engine-torque factor 0..1
    "tcs_brake",  # traction-control brake pressure on the driven axle, share of its full service brake 0..1
    "upshift",  # 1 while an automatic upshift's torque or inertia phase runs (default variant with wheels)
    "pedal_peak",  # the throttle pedal's highest value since it last fell (kickdown)
    "pedal_still_time",  # s since the throttle pedal last rose (kickdown)
    "fy_prev",  # the tyres' total side force of the previous step [N], for the lateral load transfer
    "fy_front",  # transient side force of the front axle [N] (lateral relaxation, wheel frame)
    "fy_rear",
    "sigma_kappa_front",  # relaxation length [m] the last step integrated kappa' with: its deflection / kappa'
    "sigma_kappa_rear",
)

INPUT_NAMES = tuple(s.name for s in INPUTS)
OUTPUT_NAMES = tuple(s.name for s in OUTPUTS)

if TYPE_CHECKING:  # the same enums written out (tools/signal_tables.py), so attribute access is checked
    from ._signal_enums import S, U, Y
else:
    U = IntEnum("U", [n.upper() for n in INPUT_NAMES], start=0)
    Y = IntEnum("Y", [n.upper() for n in OUTPUT_NAMES], start=0)
    S = IntEnum("S", [n.upper() for n in STATE_NAMES], start=0)

N_INPUTS = len(INPUTS)
N_OUTPUTS = len(OUTPUTS)
N_STATE = len(STATE_NAMES)

OUTPUT_EDGE_SCALE = tuple(s.edge_scale for s in OUTPUTS)

# Engine modes and clutch modes, named for the code that tests them.
ENGINE_OFF, ENGINE_CRANKING, ENGINE_RUNNING = 0, 1, 2
CLUTCH_OPEN, CLUTCH_SLIPPING, CLUTCH_LOCKED, CLUTCH_TYRE_SLIP = 0, 1, 2, 3
