"""Outputs row -> ROS 2 quantities, ROS 2 commands -> cockpit inputs (no DDS here).

The package's frames are already ROS's: the vehicle frame is ISO 8855 (x forward,
y left, z up), which is REP 103's ``base_link``, and the global x_m, y_m with the
counter-clockwise heading are REP 105's ``odom`` (x, y in the ground plane, z up).
ISO pitch (nose down +) and roll (right side down +) are right-handed rotations about
y-left and x-forward, so they are REP 103's pitch and roll as they stand."""

from __future__ import annotations

import math

from ..signals import INPUT_NAMES, OUTPUT_NAMES

_O = {n: i for i, n in enumerate(OUTPUT_NAMES)}
_I = {n: i for i, n in enumerate(INPUT_NAMES)}
DEG = math.pi / 180.0
RPM = math.pi / 30.0

#: JointState names on /singletrack/joint_states, in this order.
JOINT_NAMES = ("front_wheel", "rear_wheel", "engine")

BY_WIRE_LABELS = ("steering_angle", "acceleration", "speed")
#: By-wire speed commands: allowed [0, this] m/s.
BY_WIRE_MAX_SPEED_MPS = 100.0


class CommandError(ValueError):
    """A command message that is dropped (counted, never applied)."""


def stamp(t: float) -> tuple[int, int]:
    """Seconds -> (sec, nanosec) of builtin_interfaces/Time, to the nearest nanosecond."""
    sec, nsec = divmod(round(t * 1e9), 1_000_000_000)
    return int(sec), int(nsec)


def quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll), REP 103's fixed-axis roll, pitch, yaw."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def pose(y) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """Position (x_m, y_m, z_m) and orientation (roll, pitch, heading) of an outputs row."""
    return (
        (float(y[_O["x_m"]]), float(y[_O["y_m"]]), float(y[_O["z_m"]])),
        quaternion(y[_O["roll_deg"]] * DEG, y[_O["pitch_deg"]] * DEG, y[_O["heading_deg"]] * DEG),
    )


def twist(y) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Velocity (vx, vy, vz) [m/s] and angular velocity (roll, pitch, yaw rate) [rad/s] in base_link."""
    return (
        (float(y[_O["vx_mps"]]), float(y[_O["vy_mps"]]), float(y[_O["vz_mps"]])),
        (y[_O["roll_rate_dps"]] * DEG, y[_O["pitch_rate_dps"]] * DEG, y[_O["yaw_rate_dps"]] * DEG),
    )


def specific_force(y, g: float) -> tuple[float, float, float]:
    """What an accelerometer at the CoG reads (REP 145: gravity included, +g up at rest):
    the CoG acceleration plus the up vector's components in base_link times g."""
    roll, pitch = y[_O["roll_deg"]] * DEG, y[_O["pitch_deg"]] * DEG
    return (
        float(y[_O["ax_mps2"]]) - g * math.sin(pitch),
        float(y[_O["ay_mps2"]]) + g * math.sin(roll) * math.cos(pitch),
        float(y[_O["az_mps2"]]) + g * math.cos(roll) * math.cos(pitch),
    )


def joint_speeds(y) -> list[float]:
    """Front wheel, rear wheel, engine speed [rad/s] (JOINT_NAMES)."""
    return [
        y[_O["wheel_speed_front_rpm"]] * RPM,
        y[_O["wheel_speed_rear_rpm"]] * RPM,
        y[_O["engine_speed_rpm"]] * RPM,
    ]


def labelled_values(labels: list[str], data: list[float], allowed) -> dict[str, float]:
    """The {label: value} of a labelled Float64MultiArray; CommandError on a label not
    in ``allowed``, a repeated label, a count mismatch or a value that is not finite."""
    if len(labels) != len(data):
        raise CommandError(f"{len(labels)} labels for {len(data)} values: one label (layout.dim) per value")
    values: dict[str, float] = {}
    for label, v in zip(labels, data, strict=True):
        if label not in allowed:
            raise CommandError(f"unknown label {label!r}; allowed: {', '.join(allowed)}")
        if label in values:
            raise CommandError(f"label {label!r} given twice")
        if not math.isfinite(v):
            raise CommandError(f"{label} = {v!r}: must be a finite number")
        values[label] = float(v)
    return values


def cockpit_inputs(u, labels: list[str], data: list[float]):
    """A copy of the inputs ``u`` with a /singletrack/cockpit message applied (inputs left
    out keep their value); ranges are checked by the caller through the Simulator."""
    values = labelled_values(labels, data, INPUT_NAMES)
    out = u.copy()
    for name, v in values.items():
        out[_I[name]] = v
    return out


def by_wire_inputs(u, labels: list[str], data: list[float], max_road_wheel_angle: float, gravity: float):
    """A copy of ``u`` with the steering of a /singletrack/by_wire message applied, and the
    message's longitudinal request: ("acceleration", m/s^2), ("speed", m/s) or None. The
    steering_angle [rad, road wheel] sets steering_wheel; the request goes to the by-wire
    controller (singletrack.by_wire), which sets the pedals at every step; automatic gearbox
    in D, clutch released. The ranges are the gym's by-wire action box (the vehicle's
    road-wheel stop, +-1 g) and 0 ... BY_WIRE_MAX_SPEED_MPS."""
    values = labelled_values(labels, data, BY_WIRE_LABELS)
    out = u.copy()
    if "steering_angle" in values:
        d = values["steering_angle"]
        if abs(d) > max_road_wheel_angle:
            raise CommandError(
                f"steering_angle = {d!r} rad: allowed [-{max_road_wheel_angle:g}, {max_road_wheel_angle:g}] "
                "(the vehicle's max road-wheel angle)"
            )
        out[_I["steering_wheel"]] = d / max_road_wheel_angle
    if "acceleration" in values and "speed" in values:
        raise CommandError("acceleration and speed in one message: give one of them")
    request = None
    if "acceleration" in values:
        a = values["acceleration"]
        if abs(a) > gravity:
            raise CommandError(f"acceleration = {a!r} m/s^2: allowed [-{gravity:g}, {gravity:g}] (+-1 g)")
        request = ("acceleration", a)
    elif "speed" in values:
        v = values["speed"]
        if not 0.0 <= v <= BY_WIRE_MAX_SPEED_MPS:
            raise CommandError(f"speed = {v!r} m/s: allowed [0, {BY_WIRE_MAX_SPEED_MPS:g}]")
        request = ("speed", v)
    out[_I["gear_type_switch"]] = 1.0
    out[_I["automatic_gear"]] = 6.0
    out[_I["clutch_pedal"]] = 0.0
    return out, request
