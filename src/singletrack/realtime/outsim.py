"""Live for Speed OutSim (motion) and OutGauge (dashboard) datagrams.

Motion platforms and dashboard tools already read these formats (LFS
InSim.txt; BeamNG emits them too), so the server can drive them directly.
Layouts (little-endian, 4-byte fields)::

    OutSimPack (64 bytes, 68 with ID)      OutGaugePack (92 bytes, 96 with ID)
    0  uint32  Time [ms]                   0  uint32  Time [ms]
    4  float3  AngVel [rad/s]              4  char4   Car
    16 float   Heading [rad]               8  uint16  Flags (OG_*)
    20 float   Pitch [rad]                 10 uint8   Gear (R 0, N 1, 1st 2 ...)
    24 float   Roll [rad]                  11 uint8   PLID
    28 float3  Accel [m/s^2]               12 float   Speed [m/s]
    40 float3  Vel [m/s]                   16 float   RPM
    52 int3    Pos [1 m = 65536]           20 float   Turbo [bar]
    64 int32   ID (optional)               24 float   EngTemp [C]
                                           28 float   Fuel [0..1]
                                           32 float   OilPressure [bar]
                                           36 float   OilTemp [C]
                                           40 uint32  DashLights (DL_* available)
                                           44 uint32  ShowLights (DL_* on)
                                           48 float   Throttle, 52 Brake, 56 Clutch [0..1]
                                           60 char16  Display1, 76 char16 Display2
                                           92 int32   ID (optional)

LFS axes: X right, Y forward, Z up in the world; heading 0 faces +Y and
grows anticlockwise seen from above; pitch is anticlockwise about the car's
right axis (nose up +); roll anticlockwise about its forward axis (right side
down +). Our world x, y map to LFS X, Y (both z-up, right-handed), so
Heading = psi - pi/2, Pitch = -pitch_deg (the ISO pitch, nose down +), Roll =
roll_deg (ISO roll). Vectors are given in world axes, as LFS does; see
docs/protocol.md. Everything comes from one output row (and, for the
dashboard, the applied inputs): nothing here recomputes the model.
"""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np

from ..signals import U, Y

OUTSIM = struct.Struct("<I3fff f3f3f3i")
OUTSIM_ID = struct.Struct("<I3fff f3f3f3ii")
OUTGAUGE = struct.Struct("<I4sHBBfffffffIIfff16s16s")
OUTGAUGE_ID = struct.Struct("<I4sHBBfffffffIIfff16s16si")

OG_KM = 16384  # user prefers km/h
DL_SHIFT = 0  # bit numbers of the dash lights
DL_HANDBRAKE = 2
DL_BATTERY = 9
POS_SCALE = 65536.0
INT32_MAX = 2**31 - 1
#: The shift light comes on above this share of the engine's maximum speed.
SHIFT_LIGHT_SHARE = 0.95

DEG_TO_RAD = math.pi / 180.0
RPM_TO_RADPS = math.pi / 30.0


def _fixed(v: float) -> int:
    """Metres to LFS fixed point (1 m = 65536), clamped to int32 (about +-32 km)."""
    q = int(round(v * POS_SCALE))
    return max(-INT32_MAX - 1, min(INT32_MAX, q))


def motion(y: np.ndarray) -> dict[str, Any]:
    """OutSim's quantities in LFS axes from one output row ``y`` (edge units).
    Body-frame vectors are turned into world axes with the heading (the model
    has no suspension: the body's pitch and roll are the road's)."""
    psi = y[Y.HEADING_DEG] * DEG_TO_RAD
    c, s = math.cos(psi), math.sin(psi)
    # angular velocity: ISO body (roll p, pitch q nose-down +, yaw r) -> world x, y, z
    wp = y[Y.ROLL_RATE_DPS] * DEG_TO_RAD
    wq = y[Y.PITCH_RATE_DPS] * DEG_TO_RAD
    wr = y[Y.YAW_RATE_DPS] * DEG_TO_RAD
    ax, ay, az = y[Y.AX_MPS2], y[Y.AY_MPS2], y[Y.AZ_MPS2]
    vx, vy, vz = y[Y.VX_MPS], y[Y.VY_MPS], y[Y.VZ_MPS]
    return {
        "time_ms": int(round(y[Y.TIME_S] * 1000.0)) & 0xFFFFFFFF,
        "angvel": (c * wp - s * wq, s * wp + c * wq, wr),
        "heading": psi - 0.5 * math.pi,
        "pitch": -y[Y.PITCH_DEG] * DEG_TO_RAD,
        "roll": y[Y.ROLL_DEG] * DEG_TO_RAD,
        "accel": (c * ax - s * ay, s * ax + c * ay, az),
        "vel": (c * vx - s * vy, s * vx + c * vy, vz),
        "pos": (_fixed(y[Y.X_M]), _fixed(y[Y.Y_M]), _fixed(y[Y.Z_M])),
    }


def encode_outsim(y: np.ndarray, ident: int | None = None) -> bytes:
    m = motion(y)
    fields = (m["time_ms"], *m["angvel"], m["heading"], m["pitch"], m["roll"], *m["accel"], *m["vel"], *m["pos"])
    if ident is None:
        return OUTSIM.pack(*fields)
    return OUTSIM_ID.pack(*fields, ident)


def car_code(name: str) -> bytes:
    """Up to 3 characters and a NUL, as LFS's Car field."""
    code = "".join(ch for ch in name.upper() if ch.isalnum())[:3]
    return code.encode("ascii").ljust(4, b"\0")


def encode_outgauge(
    u: np.ndarray, y: np.ndarray, shift_rpm: float, car: bytes = b"E90\0", ident: int | None = None
) -> bytes:
    """Dashboard: gear, speed, rpm, pedals, handbrake and ignition lights from the applied
    inputs ``u`` and the output row ``y``; the shift light is on above ``shift_rpm``.

    Quantities the model does not have (turbo, temperatures, fuel, oil) are 0.
    """
    gear = int(round(y[Y.GEAR])) + 1  # R 0, N 1, 1st 2 ...
    key_on = u[U.CONTACT_KEY] > 0.5
    show = 0
    if u[U.HANDBRAKE] > 0.0:
        show |= 1 << DL_HANDBRAKE
    if key_on and y[Y.ENGINE_RUNNING] < 0.5:
        show |= 1 << DL_BATTERY
    rpm = y[Y.ENGINE_SPEED_RPM]
    if rpm > shift_rpm:
        show |= 1 << DL_SHIFT
    dash = (1 << DL_HANDBRAKE) | (1 << DL_BATTERY) | (1 << DL_SHIFT)
    throttle = u[U.THROTTLE_PEDAL]
    clutch = u[U.CLUTCH_PEDAL]
    if u[U.GEAR_TYPE_SWITCH] > 0.5:  # automatic: the pedal is ignored; show the automatic clutch
        clutch = min(1.0, max(0.0, 1.0 - 0.5 * y[Y.CLUTCH_STATE]))
    fields = (
        int(round(y[Y.TIME_S] * 1000.0)) & 0xFFFFFFFF,
        car,
        OG_KM,
        gear,
        0,
        abs(y[Y.VX_MPS]),
        rpm,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        dash,
        show,
        throttle,
        u[U.BRAKE_PEDAL],
        clutch,
        b"",
        b"",
    )
    if ident is None:
        return OUTGAUGE.pack(*fields)
    return OUTGAUGE_ID.pack(*fields, ident)


class Every:
    """Fires at ``hz`` in sim time (on the step grid, no drift)."""

    def __init__(self, hz: float, dt: float):
        self.every = max(1, int(round(1.0 / (hz * dt))))

    def due(self, k: int) -> bool:
        return k % self.every == 0
