"""Vehicle parameter files: schema, loading, validation, packing.

A vehicle file is TOML whose keys end in their unit (``mass_kg``,
``idle_speed_rpm``). Loading checks every key against the schema below and
collects *all* problems into one :class:`ParameterError`. ``pack`` turns the
validated values into the flat SI arrays the compiled core reads, indexed by
the enum ``P`` (scalars) and ``T`` (tables).

One table: a schema key that is a scalar of the core names its entry of ``P``
(``packed``) and its unit conversion (``scale``); ``P`` is built from those
names and the ``DERIVED`` entries, and ``pack`` copies the keys in one loop.
``tools/param_index.py`` writes ``P`` out as ``_param_index.py`` for the type
checker and the key table of docs/reference/vehicle-data.md.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import tyre_data
from ._jit import jit_inline
from .errors import ParameterError
from .files import builtin_names, builtin_or_path_toml
from .physics import engine
from .signals import RADPS_TO_RPM
from .tyre_data import TyreModel

RPM = 1.0 / RADPS_TO_RPM  # rpm -> rad/s
DEG = math.pi / 180.0  # deg -> rad
N_FORWARD_GEARS = 6
TABLE_WIDTH = 64  # longest engine table accepted
FUEL_CUT_FADE_RPM = 100.0  # docs/reference/equations.md#engine: full-load torque fades to 0 over the last 100 rpm

VARIANTS = ("default", "thesis")


@dataclass(frozen=True)
class Key:
    """One key of the vehicle file. A key with a ``packed`` name is a scalar of the parameter
    vector: ``pack`` writes value × ``scale`` (file unit -> SI) to ``p[P.<packed>]``, or
    ``default`` × ``scale`` when an optional key is absent. Keys without one (lists, strings,
    booleans, the file's own fields) reach the core only through the derived entries."""

    section: str
    key: str
    kind: str  # "float", "int", "str", "bool", "list"
    lo: float | None = None
    hi: float | None = None
    required: bool = True
    choices: tuple[str, ...] = ()
    doc: str = ""
    packed: str | None = None  # member of P it is packed into
    scale: float = 1.0  # file unit -> SI (RPM, DEG, or 1)
    default: float | None = None  # packed when the (optional) key is absent

    @property
    def path(self) -> str:
        return f"{self.section}.{self.key}" if self.section else self.key

    @property
    def bounds(self) -> tuple[float, float]:
        """``(lo, hi)`` of a number or list key (every one has both: tests/test_params.py)."""
        if self.lo is None or self.hi is None:
            raise TypeError(f"{self.path} has no range")
        return self.lo, self.hi

    def si_value(self, values: dict[str, Any]) -> float:
        """What ``pack`` writes to ``p[P.<packed>]`` for validated file ``values``."""
        value = values.get(self.path, self.default)
        if value is None:
            raise KeyError(f"{self.path} is absent and has no default")
        return float(value) * self.scale


def _f(
    section: str,
    key: str,
    lo: float,
    hi: float,
    packed: str | None,
    doc: str = "",
    *,
    required: bool = True,
    scale: float = 1.0,
    default: float | None = None,
) -> Key:
    return Key(section, key, "float", lo, hi, required, (), doc, packed, scale, default)


def _l(section: str, key: str, lo: float, hi: float, doc: str = "", *, scale: float = 1.0) -> Key:
    return Key(section, key, "list", lo, hi, True, (), doc, None, scale)


SCHEMA: tuple[Key, ...] = (
    Key("", "schema_version", "int", 1, 2, doc="2 adds [tyre_model]; 1 still loads"),
    Key("", "name", "str"),
    Key("", "source", "str", required=False),
    _f("environment", "gravity_mps2", 0.1, 30.0, "GRAVITY"),
    _f("environment", "air_density_kgpm3", 0.0, 5.0, "AIR_DENSITY"),
    _f("environment", "road_friction", 0.05, 2.0, "MU", "tyre-road friction coefficient mu"),
    _f("body", "mass_kg", 50.0, 60000.0, "MASS"),
    _f("body", "yaw_inertia_kgm2", 1.0, 1e6, "YAW_INERTIA", "J_z"),
    _f("body", "wheelbase_m", 0.5, 10.0, "WHEELBASE", "L"),
    _f("body", "cg_to_front_axle_m", 0.01, 10.0, "CG_A", "a (b = L - a)"),
    _f("body", "cg_height_m", 0.0, 3.0, "CG_H", "h_g"),
    _f("body", "track_front_m", 0.2, 4.0, "TRACK_F"),
    _f("body", "track_rear_m", 0.2, 4.0, "TRACK_R"),
    _f(
        "body",
        "roll_stiffness_front_share",
        0.0,
        1.0,
        "ROLL_SHARE_F",
        "front axle's share of the roll stiffness: its share of the lateral load transfer (default variant)",
        required=False,
        default=0.6,
    ),
    _f("aero", "frontal_area_m2", 0.0, 30.0, "FRONTAL_AREA", "S"),
    _f("aero", "drag_coefficient", 0.0, 3.0, "CX", "C_x"),
    _f("aero", "lift_coefficient", -5.0, 5.0, "CZ", "C_z, positive = lift (reduces the normal load)"),
    _f("aero", "pitch_moment_coefficient", -5.0, 5.0, "CMY", "C_My"),
    _f("rolling_resistance", "f0", 0.0, 0.5, "F0", "f = f0 + K V^2"),
    _f("rolling_resistance", "k_s2pm2", 0.0, 1e-3, "K_ROLL", "K in f = f0 + K V^2"),
    _f("steering", "max_road_wheel_angle_deg", 1.0, 60.0, "DELTA_MAX", "at steering_wheel = 1", scale=DEG),
    _f("steering", "steering_ratio", 1.0, 50.0, "STEER_RATIO", "steering-wheel angle / road-wheel angle"),
    _f("steering", "mechanical_trail_m", -0.2, 0.2, "MECH_TRAIL", "for the steering-wheel feedback torque"),
    _f("engine", "idle_speed_rpm", 100.0, 5000.0, "IDLE_SPEED", scale=RPM),
    _f("engine", "max_speed_rpm", 500.0, 25000.0, "MAX_SPEED", "fuel cut", scale=RPM),
    _f("engine", "stall_speed_rpm", 0.0, 5000.0, "STALL_SPEED", scale=RPM),
    _f("engine", "inertia_kgm2", 0.001, 20.0, "ENGINE_INERTIA", "crank, flywheel, clutch"),
    _f("engine", "idle_governor_gain_nmsprad", 0.0, 1e4, "GOV_GAIN", "N m per rad/s below idle"),
    _l("engine", "full_load_speed_rpm", 1.0, 25000.0, "full-load torque curve: speeds", scale=RPM),
    _l("engine", "full_load_torque_nm", 0.0, 1e5, "full-load torque curve: torques"),
    _f("engine", "zero_speed_torque_nm", 0.0, 1e5, "ZERO_SPEED_TORQUE", "full load at 0 rpm"),
    _f(
        "engine",
        "breakaway_torque_nm",
        0.0,
        1e4,
        "BREAKAWAY",
        "friction and compression of a standing engine",
        required=False,
        default=0.0,
    ),
    _l("engine", "drag_speed_rpm", 1.0, 25000.0, "closed-throttle drag curve: speeds", scale=RPM),
    _l("engine", "drag_torque_nm", 0.0, 1e5, "closed-throttle drag curve: torque magnitudes"),
    _f("clutch", "max_torque_nm", 1.0, 1e5, "CLUTCH_MAX_TORQUE", "capacity with the pedal released"),
    Key("gearbox", "ratio_method", "str", choices=("manual", "geometric")),
    Key("gearbox", "forward_ratios", "list", 0.05, 30.0, required=False, doc="1st to 6th, for ratio_method manual"),
    _f("gearbox", "reverse_ratio", 0.05, 30.0, None, "magnitude; absent = i_1 (eq. 1-5)", required=False),
    _f("gearbox", "geometric_top_ratio", 0.05, 10.0, None, "i_n, for ratio_method geometric", required=False),
    _f("gearbox", "geometric_step", 1.0, 5.0, None, "k, for ratio_method geometric", required=False),
    _f("gearbox", "efficiency", 0.3, 1.0, "ETA", "gearbox and final drive"),
    _f("final_drive", "ratio", 0.5, 30.0, "FINAL_DRIVE"),
    Key("final_drive", "driven_axle", "str", choices=("rear", "front")),
    _f("wheels", "dynamic_radius_m", 0.05, 2.0, "WHEEL_RADIUS"),
    _f("wheels", "inertia_each_kgm2", 0.0, 200.0, None, "one wheel (packed: the four together)"),
    _f("tyre_front", "b_per_rad", 0.1, 200.0, "TF_B", "Magic Formula B"),
    _f("tyre_front", "c_shape", 0.1, 3.0, "TF_C", "Magic Formula C"),
    _f("tyre_front", "e_curvature", -20.0, 1.0, "TF_E", "Magic Formula E"),
    _f("tyre_front", "pneumatic_trail_m", 0.0, 0.2, "TRAIL", "at small slip"),
    _f("tyre_rear", "b_per_rad", 0.1, 200.0, "TR_B"),
    _f("tyre_rear", "c_shape", 0.1, 3.0, "TR_C"),
    _f("tyre_rear", "e_curvature", -20.0, 1.0, "TR_E"),
    _f("brakes", "front_coefficient", 0.0, 5.0, "BRAKE_F", "force = coefficient x axle load x pedal"),
    _f("brakes", "rear_coefficient", 0.0, 5.0, "BRAKE_R"),
    _f("brakes", "handbrake_coefficient", 0.0, 5.0, "HANDBRAKE", "on the rear axle"),
    _f(
        "brakes",
        "front_torque_max_nm",
        1.0,
        1e6,
        None,
        "front axle's brake torque at full pedal (wheel model); absent: the coefficient rule",
        required=False,
    ),
    _f("brakes", "rear_torque_max_nm", 1.0, 1e6, None, "rear axle's, with front_torque_max_nm", required=False),
    _f("automatic", "upshift_speed_light_rpm", 100.0, 25000.0, "UP_LIGHT", scale=RPM),
    _f("automatic", "upshift_speed_full_rpm", 100.0, 25000.0, "UP_FULL", scale=RPM),
    _f("automatic", "downshift_speed_light_rpm", 100.0, 25000.0, "DOWN_LIGHT", scale=RPM),
    _f("automatic", "downshift_speed_full_rpm", 100.0, 25000.0, "DOWN_FULL", scale=RPM),
    _f("automatic", "shift_time_s", 0.0, 5.0, "SHIFT_TIME", "clutch open and throttle cut during a shift"),
    _f("automatic", "launch_speed_rpm", 100.0, 25000.0, "LAUNCH_SPEED", scale=RPM),
    _f(
        "automatic",
        "torque_phase_s",
        0.0,
        2.0,
        "TORQUE_PHASE",
        "upshift: the on-coming clutch takes the torque (default variant with wheels)",
        required=False,
        default=0.1,
    ),
    _f(
        "automatic",
        "inertia_phase_s",
        0.01,
        5.0,
        "INERTIA_PHASE",
        "upshift: the engine brought to the new gear's speed (default variant with wheels)",
        required=False,
        default=0.3,
    ),
    _f(
        "automatic",
        "kickdown_settle_s",
        0.0,
        2.0,
        "KICKDOWN_SETTLE",
        "a downshift the rising pedal asks for waits until the pedal is still this long",
        required=False,
        default=0.1,
    ),
    _f(
        "torque_converter",
        "k_factor_stall_rpmpsqrtnm",
        10.0,
        2000.0,
        "TC_K_STALL",
        "K = impeller speed / sqrt(impeller torque) below the coupling point; its presence gives the "
        'car a converter (docs/model.md "Torque converter")',
        required=False,
        default=0.0,
        scale=RPM,
    ),
    _f(
        "torque_converter",
        "stall_torque_ratio",
        1.0,
        3.0,
        "TC_TR_STALL",
        "turbine over impeller torque at stall (turbine standing)",
        required=False,
        default=2.0,
    ),
    _f(
        "torque_converter",
        "coupling_speed_ratio",
        0.5,
        0.98,
        "TC_SR_COUPLING",
        "turbine over impeller speed where the torque ratio reaches 1",
        required=False,
        default=0.85,
    ),
    _f(
        "torque_converter",
        "k_factor_overrun_rpmpsqrtnm",
        10.0,
        5000.0,
        "TC_K_OVERRUN",
        "K of the overrun (turbine faster): T = (omega_t^2 - omega_p^2) / K^2; absent: "
        "K_stall sqrt(1 - SR_c^2), the coupling range continued",
        required=False,
        default=0.0,
        scale=RPM,
    ),
    Key(
        "torque_converter",
        "lockup_min_gear",
        "int",
        1,
        N_FORWARD_GEARS,
        required=False,
        doc="the lock-up clutch closes in this gear and above",
        packed="TC_LOCKUP_GEAR",
        default=1.0,
    ),
    _f(
        "torque_converter",
        "lockup_min_speed_mps",
        0.0,
        100.0,
        "TC_LOCKUP_SPEED",
        "... and at or above this road speed",
        required=False,
        default=0.0,
    ),
    _f(
        "torque_converter",
        "lockup_coast_release_mps",
        0.0,
        100.0,
        "TC_LOCKUP_COAST",
        "at a closed throttle the lock-up stays open below this road speed (0: never released)",
        required=False,
        default=0.0,
    ),
    _f("low_speed", "kinematic_below_mps", 0.01, 30.0, "KIN_BELOW"),
    _f("low_speed", "dynamic_above_mps", 0.02, 60.0, "DYN_ABOVE"),
    Key(
        "wheels",
        "spin_states",
        "bool",
        required=False,
        doc="deprecated: leave it out (true warns once, false is refused); default always runs the wheel model",
    ),
    Key("driver_aids", "abs", "bool", required=False, doc="anti-lock brakes (default variant only)"),
    Key("driver_aids", "tcs", "bool", required=False, doc="traction control (default variant only)"),
    _f("thesis", "velocity_floor_min_mps", 0.1, 30.0, "FLOOR_MIN", "velocity floor of the thesis variant (eq. 3-1)"),
    _f("thesis", "velocity_floor_end_mps", 0.1, 60.0, "FLOOR_END", "velocity floor of the thesis variant (eq. 3-1)"),
    Key(
        "driver",
        "head_position_m",
        "list",
        -10.0,
        10.0,
        required=False,
        doc="[x, y, z] of the driver's head from the CoG, for the motion cue; absent: the E90's (docs/motion.md)",
    ),
)

SCHEMA_BY_PATH = {k.path: k for k in SCHEMA}
SECTIONS = sorted({k.section for k in SCHEMA if k.section})

#: The schema keys ``pack`` copies into ``p`` (value × scale), in index order.
PACKED_KEYS: tuple[Key, ...] = tuple(k for k in SCHEMA if k.packed)

#: The rest of the scalar parameter vector, filled by ``pack``'s derived section, in index
#: order after the packed keys. Runs that code indexes by offset stay together: RATIO_R ...
#: RATIO_6 (``gear_ratio``: ``P.RATIO_R + gear + 1``) and each _F/_R pair (``P.C_KAPPA_F + axle``).
DERIVED: tuple[tuple[str, str], ...] = (
    ("CG_B", "b = L - a, CoG to rear axle [m]"),
    ("N_FULL_LOAD", "points of the full-load curve (table rows T.FULL_LOAD_*)"),
    ("N_DRAG", "points of the drag curve (table rows T.DRAG_*)"),
    ("FADE_WIDTH", "full-load torque fades to 0 over the last 100 rpm below max_speed [rad/s]"),
    ("RATIO_R", "reverse, signed (negative); RATIO_R + gear + 1 indexes gears -1..6"),
    ("RATIO_N", "neutral: 0"),
    *((f"RATIO_{j}", f"gear {j} (forward_ratios, or the geometric ratios)") for j in range(1, N_FORWARD_GEARS + 1)),
    ("DRIVEN_REAR", "1.0 = rear-wheel drive, 0.0 = front (final_drive.driven_axle)"),
    ("WHEEL_INERTIA_TOTAL", "four wheels: 4 x wheels.inertia_each_kgm2 [kg m^2]"),
    # variant switches (1.0 = on): docs/reference/variants.md, every [beyond] item of the default model
    ("F_ENGINE_DYNAMIC", "engine inertia, friction clutch, drag torque, idle governor, stall"),
    ("F_BANK", "gravity term of the bank angle"),
    ("F_FULL_LOADS", "grade, bank and lift in the axle loads"),
    ("F_EFFICIENCY_BOTH_WAYS", "gearbox losses opposing the power flow both ways"),
    ("F_WHEELS", "wheel spin states and PAC2002 combined-slip tyres: the default variant's model (docs/model.md)"),
    ("ABS_ON", "anti-lock brakes (1.0 = on; only with F_WHEELS)"),
    ("TCS_ON", "traction control (1.0 = on; only with F_WHEELS)"),
    ("J_FRONT", "wheel inertia of the front axle [kg m^2]"),
    ("J_REAR", "wheel inertia of the rear axle [kg m^2]"),
    ("C_KAPPA_F", "axle slip stiffness at the static load [N]"),
    ("C_KAPPA_R", ""),
    ("C_ALPHA_F", "axle cornering stiffness at the static load [N/rad]"),
    ("C_ALPHA_R", ""),
    ("D_LOW_F", "low-speed slip damping at rest [s/m]"),
    ("D_LOW_R", ""),
    ("KAPPA_PEAK_F", "slip of peak F_x at the static load on a road of friction 1 (x the axle's mu: the aids' target)"),
    ("KAPPA_PEAK_R", ""),
    ("SIGMA_F", "longitudinal relaxation length at the static load [m]"),
    ("SIGMA_R", ""),
    ("LAUNCH_TORQUE", "T_max at the automatic clutch's launch speed [N m]"),
    ("HAS_CONVERTER", "1.0 = the engine drives the gearbox through a torque converter ([torque_converter])"),
    ("BRAKE_TORQUE_F", "front axle's brake torque at full pedal [N m] (wheel model); 0: the coefficient rule"),
    ("BRAKE_TORQUE_R", ""),
)

#: Names of ``P`` in index order: the packed keys, the derived entries, then ``N`` (the length).
P_NAMES: tuple[str, ...] = (*(str(k.packed) for k in PACKED_KEYS), *(name for name, _ in DERIVED), "N")

if TYPE_CHECKING:  # the same enum written out (tools/param_index.py), so attribute access is checked
    from ._param_index import P
else:
    P = IntEnum("P", P_NAMES, start=0, module=__name__)
    P.__doc__ = "Indices of the scalar parameter vector (all SI): the packed schema keys, then ``DERIVED``."


class T(IntEnum):
    """Rows of the table array (SI: rad/s and N m)."""

    FULL_LOAD_SPEED = 0
    FULL_LOAD_TORQUE = 1
    DRAG_SPEED = 2
    DRAG_TORQUE = 3
    TYRE_FRONT = 4  # PAC2002 coefficients (TC order), flat from row 4 on: 2 rows
    TYRE_REAR = 6
    N = 8


@jit_inline
def gear_ratio(p, gear):
    """Signed gearbox ratio i_g of gear -1 ... 6 (0 in neutral): the one place the run
    ``RATIO_R ... RATIO_6`` is indexed, for the compiled step and plain Python alike."""
    return p[P.RATIO_R + gear + 1]


@jit_inline
def full_load_torque_at(p, tab, w_e):
    """T_max(w_e) [N m] of a packed vehicle (:func:`physics.engine.full_load_torque`): the
    curve's wiring to ``p`` and ``tab`` written once, beside the layout it reads, for the
    step, the packer's launch torque and the derived top speeds alike."""
    return engine.full_load_torque(
        w_e,
        tab,
        T.FULL_LOAD_SPEED,
        T.FULL_LOAD_TORQUE,
        int(p[P.N_FULL_LOAD]),
        p[P.ZERO_SPEED_TORQUE],
        p[P.MAX_SPEED],
        p[P.FADE_WIDTH],
    )


#: Why ``wheels.spin_states = false`` is refused: the axle-mode model it chose is gone.
SPIN_STATES_OFF = (
    "the axle-mode model is no longer offered: the default variant runs the wheel model for every file "
    "and the thesis variant the report's model (docs/model.md); remove the key or set it to true"
)

#: Why ``wheels.spin_states = true`` is warned about (once per place that loads it, Python's
#: default warning filter): the key chooses nothing any more.
SPIN_STATES_DEPRECATED = "the key is deprecated and does nothing (every default file runs the wheel model); remove it"

#: Damping ratio of the body on its tyres' longitudinal compliance at rest (docs/model.md).
REST_DAMPING_RATIO = 0.7

VARIANT_FLAGS = {
    "default": {f: 1.0 for f in P.__members__ if f.startswith("F_")},
    "thesis": {f: 0.0 for f in P.__members__ if f.startswith("F_")},
}


def geometric_ratios(top_ratio: float, step: float, n: int = N_FORWARD_GEARS) -> list[float]:
    """Gear ratios 1..n of the report's automatic ratio calculator, eq. 1-2 ... 1-4.

    i_j = i_n * k**(n - j): a geometric progression ending at the top gear.
    """
    return [top_ratio * step ** (n - j) for j in range(1, n + 1)]


@dataclass
class Vehicle:
    """A validated vehicle file. ``values`` maps 'section.key' to file values."""

    name: str
    source: str
    path: str
    values: dict[str, Any]
    forward_ratios: list[float] = field(default_factory=list)
    reverse_ratio: float = 0.0  # magnitude
    tyre_model: TyreModel | None = None  # PAC2002 tyres of both axles (docs/tyres.md)
    tyre_table: dict[str, Any] | None = None  # the file's [tyre_model] as written
    base_dir: Path | None = None  # folder a relative tyre_file is read from

    def get(self, path: str) -> Any:
        return self.values[path]

    def with_values(self, overrides: dict[str, Any]) -> Vehicle:
        """A copy with some keys replaced (file units), validated again."""
        for k in overrides:
            if k not in SCHEMA_BY_PATH:
                raise ParameterError([f"{self.path}: unknown key '{k}' (known: see the vehicle file schema)"])
        data = _nest({**self.values, **overrides})
        if self.tyre_table is not None:
            data["tyre_model"] = self.tyre_table
        return vehicle_from_dict(data, self.path, self.base_dir)


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    """``{"section.key": v}`` as the file's tables ``{"section": {"key": v}}``."""
    out: dict[str, Any] = {}
    for k, v in flat.items():
        sec, _, key = k.rpartition(".")
        (out.setdefault(sec, {}) if sec else out)[key] = v
    return out


def builtin_vehicle_names() -> list[str]:
    return builtin_names("vehicles")


def load_vehicle(vehicle: str | Path | Vehicle | None = None) -> Vehicle:
    """Load a vehicle by built-in name or path; ``None`` is ``bmw_e90_320i``."""
    if isinstance(vehicle, Vehicle):
        return vehicle
    if vehicle is None:
        vehicle = "bmw_e90_320i"
    data, label, base_dir = builtin_or_path_toml("vehicle", "vehicles", str(vehicle), _parameter_error)
    if not data:
        raise ParameterError(
            [f"{label}: the file is empty (no keys): a vehicle file needs every key of the built-in bmw_e90_320i"]
        )
    return vehicle_from_dict(data, label, base_dir)


def _parameter_error(message: str) -> ParameterError:
    return ParameterError([message])


def _check_number(label: str, k: Key, value: Any, problems: list[str]) -> bool:
    lo, hi = k.bounds
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        problems.append(f"{label}: {k.path} = {value!r}: must be a number in [{lo:g}, {hi:g}]")
        return False
    if not math.isfinite(value) or value < lo or value > hi:
        problems.append(f"{label}: {k.path} = {value!r}: out of range, allowed [{lo:g}, {hi:g}]")
        return False
    return True


def vehicle_from_dict(data: dict[str, Any], label: str = "<dict>", base_dir: Path | None = None) -> Vehicle:
    """Validate a parsed vehicle file; raise one ParameterError listing all problems."""
    problems: list[str] = []
    values: dict[str, Any] = {}
    tyre_table = data.get("tyre_model")
    data = {k: v for k, v in data.items() if k != "tyre_model"}
    for top, val in data.items():
        if isinstance(val, dict):
            if top not in SECTIONS:
                problems.append(f"{label}: unknown section [{top}] (allowed: {', '.join(SECTIONS + ['tyre_model'])})")
                continue
            for key, v in val.items():
                if f"{top}.{key}" not in SCHEMA_BY_PATH:
                    known = ", ".join(k.key for k in SCHEMA if k.section == top)
                    problems.append(f"{label}: unknown key {top}.{key} (allowed in [{top}]: {known})")
                else:
                    values[f"{top}.{key}"] = v
        elif top in SCHEMA_BY_PATH:
            values[top] = val
        else:
            problems.append(f"{label}: unknown key '{top}'")
    bad: set[str] = set()
    for k in SCHEMA:
        n_before = len(problems)
        if k.path not in values:
            if k.required:
                problems.append(f"{label}: missing key {k.path}")
            continue
        v = values[k.path]
        if k.kind == "float":
            _check_number(label, k, v, problems)
        elif k.kind == "int":
            lo, hi = k.bounds
            if isinstance(v, bool) or not isinstance(v, int) or not (lo <= v <= hi):
                problems.append(f"{label}: {k.path} = {v!r}: must be an integer in [{lo}, {hi}]")
        elif k.kind == "bool":
            if not isinstance(v, bool):
                problems.append(f"{label}: {k.path} = {v!r}: must be true or false")
            elif k.path == "wheels.spin_states" and not v:
                problems.append(f"{label}: {k.path} = false: {SPIN_STATES_OFF}")
            elif k.path == "wheels.spin_states":
                warnings.warn(f"{label}: {k.path} = true: {SPIN_STATES_DEPRECATED}", FutureWarning, stacklevel=2)
        elif k.kind == "str":
            if not isinstance(v, str):
                problems.append(f"{label}: {k.path} = {v!r}: must be a string")
            elif k.choices and v not in k.choices:
                problems.append(f"{label}: {k.path} = {v!r}: allowed values are {', '.join(k.choices)}")
        elif k.kind == "list":
            if not isinstance(v, list) or not v:
                problems.append(f"{label}: {k.path} = {v!r}: must be a non-empty list of numbers")
                bad.add(k.path)
                continue
            if len(v) > TABLE_WIDTH:
                problems.append(f"{label}: {k.path}: {len(v)} points, at most {TABLE_WIDTH} allowed")
            lo, hi = k.bounds
            for i, x in enumerate(v):
                if (
                    isinstance(x, bool)
                    or not isinstance(x, (int, float))
                    or not math.isfinite(x)
                    or not (lo <= x <= hi)
                ):
                    problems.append(f"{label}: {k.path}[{i}] = {x!r}: must be a number in [{lo:g}, {hi:g}]")
        if len(problems) > n_before:
            bad.add(k.path)
    _cross_checks(label, {k: x for k, x in values.items() if k not in bad}, problems, set(values))
    tyres = _tyre_model(tyre_table, values, label, base_dir, problems)
    if problems:
        raise ParameterError(problems)
    method = values["gearbox.ratio_method"]
    if method == "manual":
        forward = [float(x) for x in values["gearbox.forward_ratios"]]
    else:
        forward = geometric_ratios(
            float(values["gearbox.geometric_top_ratio"]), float(values["gearbox.geometric_step"])
        )
    reverse = float(values.get("gearbox.reverse_ratio", forward[0]))
    return Vehicle(
        str(values["name"]), str(values.get("source", "")), label, values, forward, reverse, tyres, tyre_table, base_dir
    )


def _tyre_model(table, values, label, base_dir, problems) -> TyreModel | None:
    """The vehicle's PAC2002 tyres: its [tyre_model] table (schema 2), or for a file without
    one the reference tyre with LKY matched to its [tyre_front]/[tyre_rear] B C F_z
    (``tyre_data.legacy_tyre_model``). Problems are appended, nothing raised."""
    if table is not None and not isinstance(table, dict):
        problems.append(f"{label}: tyre_model = {table!r}: must be a table")
        return None
    if table is not None and values.get("schema_version") == 1:
        problems.append(f"{label}: [tyre_model] needs schema_version = 2")
        return None
    try:
        if table is not None:
            model = tyre_data.tyre_model_from_table(table, label, base_dir)
        elif not problems:
            model = tyre_data.legacy_tyre_model(values, label)
        else:
            return None
    except ParameterError as exc:
        problems.extend(exc.problems)
        return None
    if not problems:  # the static loads need valid body keys
        m, g = values["body.mass_kg"], values["environment.gravity_mps2"]
        wb, a = values["body.wheelbase_m"], values["body.cg_to_front_axle_m"]
        static = (m * g * (wb - a) / wb, m * g * a / wb)
        problems.extend(tyre_data.check_behaviour(model, static, values["environment.road_friction"], label))
    return model


def _cross_checks(label: str, v: dict[str, Any], problems: list[str], present: set[str]) -> None:
    """Checks between keys; each runs only when the keys it reads passed their own checks."""

    def has(*keys):
        return all(k in v for k in keys)

    if has("body.wheelbase_m", "body.cg_to_front_axle_m") and not v["body.cg_to_front_axle_m"] < v["body.wheelbase_m"]:
        problems.append(
            f"{label}: body.cg_to_front_axle_m = {v['body.cg_to_front_axle_m']!r}: "
            f"must be less than body.wheelbase_m = {v['body.wheelbase_m']!r}"
        )
    if has("engine.idle_speed_rpm", "engine.max_speed_rpm", "engine.stall_speed_rpm"):
        idle, vmax, stall = v["engine.idle_speed_rpm"], v["engine.max_speed_rpm"], v["engine.stall_speed_rpm"]
        if not stall < idle < vmax:
            problems.append(
                f"{label}: engine speeds must satisfy stall_speed_rpm < idle_speed_rpm < max_speed_rpm "
                f"(got {stall!r}, {idle!r}, {vmax!r})"
            )
    for sp, tq in (("full_load_speed_rpm", "full_load_torque_nm"), ("drag_speed_rpm", "drag_torque_nm")):
        if has(f"engine.{sp}", f"engine.{tq}") and len(v[f"engine.{sp}"]) != len(v[f"engine.{tq}"]):
            problems.append(
                f"{label}: engine.{sp} has {len(v[f'engine.{sp}'])} points but engine.{tq} has "
                f"{len(v[f'engine.{tq}'])}: tables must have the same length"
            )
        if has(f"engine.{sp}"):
            xs = v[f"engine.{sp}"]
            bad = [i for i in range(1, len(xs)) if not xs[i] > xs[i - 1]]
            if bad:
                problems.append(
                    f"{label}: engine.{sp} = {xs!r}: must increase strictly "
                    f"(point {bad[0]} = {xs[bad[0]]!r} after {xs[bad[0] - 1]!r})"
                )
    method = v.get("gearbox.ratio_method")
    if method == "manual":
        fr = v.get("gearbox.forward_ratios")
        if fr is None:
            if "gearbox.forward_ratios" not in present:
                problems.append(f'{label}: missing key gearbox.forward_ratios (needed for ratio_method = "manual")')
        elif len(fr) != N_FORWARD_GEARS:
            problems.append(f"{label}: gearbox.forward_ratios has {len(fr)} ratios: exactly {N_FORWARD_GEARS} allowed")
        elif any(not fr[i] < fr[i - 1] for i in range(1, len(fr))):
            problems.append(f"{label}: gearbox.forward_ratios = {fr!r}: must decrease from 1st to 6th gear")
    elif method == "geometric":
        for key in ("geometric_top_ratio", "geometric_step"):
            if f"gearbox.{key}" not in present:
                problems.append(f'{label}: missing key gearbox.{key} (needed for ratio_method = "geometric")')
    for kind in ("light", "full"):
        dn, up = f"automatic.downshift_speed_{kind}_rpm", f"automatic.upshift_speed_{kind}_rpm"
        if has(dn, up) and not v[dn] < v[up]:
            problems.append(f"{label}: {dn} = {v[dn]!r}: must be below {up} = {v[up]!r}")
    if (
        has("automatic.upshift_speed_full_rpm", "engine.max_speed_rpm")
        and not v["automatic.upshift_speed_full_rpm"] <= v["engine.max_speed_rpm"]
    ):
        problems.append(
            f"{label}: automatic.upshift_speed_full_rpm = {v['automatic.upshift_speed_full_rpm']!r}: "
            f"must not exceed engine.max_speed_rpm = {v['engine.max_speed_rpm']!r}"
        )
    _converter_checks(label, v, problems, present)
    given = [k for k in ("brakes.front_torque_max_nm", "brakes.rear_torque_max_nm") if k in present]
    if len(given) == 1:
        other = "brakes.rear_torque_max_nm" if given[0].startswith("brakes.front") else "brakes.front_torque_max_nm"
        problems.append(f"{label}: {given[0]} is given without {other}: give both axles' brake torques or neither")
    for lo, hi in (
        ("low_speed.kinematic_below_mps", "low_speed.dynamic_above_mps"),
        ("thesis.velocity_floor_min_mps", "thesis.velocity_floor_end_mps"),
    ):
        if has(lo, hi) and not v[lo] < v[hi]:
            problems.append(f"{label}: {lo} = {v[lo]!r}: must be below {hi} = {v[hi]!r}")


def _converter_checks(label: str, v: dict[str, Any], problems: list[str], present: set[str]) -> None:
    """[torque_converter]: its K-factor present, and no converter that
    makes power (TR(SR) SR above 1 somewhere in its converter range)."""
    from .physics import torque_converter

    if not any(k.startswith("torque_converter.") for k in present):
        return
    if "torque_converter.k_factor_stall_rpmpsqrtnm" not in present:
        problems.append(f"{label}: [torque_converter] needs k_factor_stall_rpmpsqrtnm (the converter's K-factor)")
    tr, sr = v.get("torque_converter.stall_torque_ratio", 2.0), v.get("torque_converter.coupling_speed_ratio", 0.85)
    if isinstance(tr, (int, float)) and isinstance(sr, (int, float)):
        eff = torque_converter.max_efficiency(float(tr), float(sr))
        if eff >= 1.0:
            problems.append(
                f"{label}: torque_converter.stall_torque_ratio = {tr!r} with coupling_speed_ratio = {sr!r}: "
                f"the converter's efficiency would reach {eff:.3f}; allowed below 1"
            )


def tyre_offset(row: int) -> int:
    """Offset of a tyre's coefficients in the flattened table array."""
    return int(row) * TABLE_WIDTH


def _pack_tyres(vehicle: Vehicle, p: np.ndarray, tab: np.ndarray) -> None:
    """PAC2002 coefficients into the table rows ``T.TYRE_*`` and the derived wheel
    quantities at the static loads (slip and cornering stiffness, peak slip, damping)."""
    from .physics import pac2002

    if vehicle.tyre_model is None:
        return
    flat = tab.reshape(tab.size)
    front, rear = tyre_data.tyre_arrays(vehicle)
    front = front.copy()
    rear = rear.copy()
    # The single track has no use for the rear aligning torque: without its moment
    # coefficients the tyre formula skips it (the forces do not depend on them).
    for name in ("QDZ1", "QDZ2", "QDZ6", "QDZ7", "SSZ1", "SSZ2"):
        rear[pac2002.TC[name]] = 0.0
    # No longitudinal force at zero slip: the F_x shifts S_Hx, S_Vx (rolling-resistance-like
    # offsets of the measured tyre) would push a standing car; rolling resistance is the
    # vehicle file's own torque on the wheels (docs/model.md).
    for coeffs in (front, rear):
        for name in ("PHX1", "PHX2", "PVX1", "PVX2"):
            coeffs[pac2002.TC[name]] = 0.0
    for row, coeffs in ((T.TYRE_FRONT, front), (T.TYRE_REAR, rear)):
        o = tyre_offset(row)
        flat[o : o + coeffs.size] = coeffs
    p[P.J_FRONT] = 0.5 * p[P.WHEEL_INERTIA_TOTAL]
    p[P.J_REAR] = 0.5 * p[P.WHEEL_INERTIA_TOTAL]
    g = p[P.GRAVITY]
    L = p[P.WHEELBASE]
    static = (p[P.MASS] * g * p[P.CG_B] / L, p[P.MASS] * g * p[P.CG_A] / L)
    kappas = np.linspace(0.0, 1.0, 2001)
    for i, (row, fz) in enumerate(zip((T.TYRE_FRONT, T.TYRE_REAR), static, strict=True)):
        o = tyre_offset(row)
        c_kappa, c_alpha = pac2002.axle_slip_stiffness(fz, flat, o)
        sigma, _ = pac2002.relaxation_lengths(fz, flat, o)
        p[P.C_KAPPA_F + i] = c_kappa
        p[P.C_ALPHA_F + i] = c_alpha
        p[P.SIGMA_F + i] = max(sigma, 0.02)
        # body mass on the axle against its tyres' longitudinal spring C / sigma
        damping = 2.0 * REST_DAMPING_RATIO * math.sqrt(c_kappa / max(sigma, 0.02) * fz / g)
        p[P.D_LOW_F + i] = damping / c_kappa
        # at unit friction: the peak slip scales with the road's mu (the slip stiffness does not),
        # so the driver aids take mu times it for the mu under each axle in each step
        fx = [pac2002.axle_fx0(k, fz, 1.0, flat, o) for k in kappas]
        p[P.KAPPA_PEAK_F + i] = float(kappas[int(np.argmax(fx))])


def set_driver_aids(p: np.ndarray, variant: str, aids: dict[str, Any] | None, label: str = "driver_aids") -> None:
    """Override the vehicle file's driver aids in a packed vector: ``aids`` maps "abs" and
    "tcs" to booleans. Switching one on in the thesis variant is an error (it has none)."""
    if not aids:
        return
    if not isinstance(aids, dict):
        raise ParameterError([f"{label} = {aids!r}: must be a mapping of abs/tcs to true or false"])
    for key, value in aids.items():
        if key not in ("abs", "tcs"):
            raise ParameterError([f"{label}.{key}: unknown driver aid (allowed: abs, tcs)"])
        if not isinstance(value, (bool, np.bool_)):
            raise ParameterError([f"{label}.{key} = {value!r}: must be true or false"])
        if variant != "default":
            if value:
                raise ParameterError([f"{label}.{key} = true: the {variant} variant has no driver aids"])
            continue
        p[P.ABS_ON if key == "abs" else P.TCS_ON] = 1.0 if value else 0.0


def pack(vehicle: Vehicle, variant: str = "default") -> tuple[np.ndarray, np.ndarray]:
    """SI parameter vector (index ``P``) and table array (rows ``T``) for the core."""
    if variant not in VARIANTS:
        raise ParameterError([f"variant = {variant!r}: allowed values are {', '.join(VARIANTS)}"])
    v = vehicle.values
    p = np.zeros(P.N, dtype=np.float64)
    for k in PACKED_KEYS:  # the schema's scalars: file value x scale (SI)
        p[P[str(k.packed)]] = k.si_value(v)
    # derived entries (DERIVED)
    p[P.CG_B] = v["body.wheelbase_m"] - v["body.cg_to_front_axle_m"]
    p[P.N_FULL_LOAD] = len(v["engine.full_load_speed_rpm"])
    p[P.N_DRAG] = len(v["engine.drag_speed_rpm"])
    p[P.FADE_WIDTH] = FUEL_CUT_FADE_RPM * RPM
    p[P.RATIO_R] = -vehicle.reverse_ratio
    p[P.RATIO_N] = 0.0
    for j, r in enumerate(vehicle.forward_ratios):
        p[P.RATIO_1 + j] = r
    p[P.DRIVEN_REAR] = 1.0 if v["final_drive.driven_axle"] == "rear" else 0.0
    p[P.WHEEL_INERTIA_TOTAL] = 4.0 * v["wheels.inertia_each_kgm2"]
    for flag, on in VARIANT_FLAGS[variant].items():
        p[P[flag]] = on
    if variant == "default":  # driver aids: default variant only (thesis ignores them)
        p[P.ABS_ON] = 1.0 if v.get("driver_aids.abs", False) else 0.0
        p[P.TCS_ON] = 1.0 if v.get("driver_aids.tcs", False) else 0.0
    tab = np.zeros((T.N, TABLE_WIDTH), dtype=np.float64)
    for row, key in (
        (T.FULL_LOAD_SPEED, "engine.full_load_speed_rpm"),
        (T.FULL_LOAD_TORQUE, "engine.full_load_torque_nm"),
        (T.DRAG_SPEED, "engine.drag_speed_rpm"),
        (T.DRAG_TORQUE, "engine.drag_torque_nm"),
    ):
        vals = v[key]
        tab[row, : len(vals)] = np.asarray(vals, dtype=np.float64) * SCHEMA_BY_PATH[key].scale
    _pack_tyres(vehicle, p, tab)
    p[P.LAUNCH_TORQUE] = full_load_torque_at(p, tab, p[P.LAUNCH_SPEED])
    if "torque_converter.k_factor_stall_rpmpsqrtnm" in v:
        p[P.HAS_CONVERTER] = 1.0
        if "torque_converter.k_factor_overrun_rpmpsqrtnm" not in v:
            p[P.TC_K_OVERRUN] = p[P.TC_K_STALL] * math.sqrt(1.0 - p[P.TC_SR_COUPLING] ** 2)
    if p[P.F_WHEELS] > 0.5:  # brake torques act in the wheel model only
        p[P.BRAKE_TORQUE_F] = v.get("brakes.front_torque_max_nm", 0.0)
        p[P.BRAKE_TORQUE_R] = v.get("brakes.rear_torque_max_nm", 0.0)
    return p, tab


def parameter_digest(p: np.ndarray, tab: np.ndarray) -> bytes:
    """8 bytes that identify a packed vehicle + variant (a client or a log compares them)."""
    import hashlib

    h = hashlib.sha256()
    h.update(np.ascontiguousarray(p, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(tab, dtype="<f8").tobytes())
    h.update(repr(tab.shape).encode())
    return h.digest()[:8]
