"""The live motion cue: one ``motion.Cue`` step per server tick, packed into the
cue datagram (docs/protocol.md, "Motion cue datagram").

The hook is what ``serve --motion`` (and ``drive --motion``) add to a loop: create
it from the options with ``make_cue_hook``, call ``step(outputs, seq, flags)`` once
per step after the model, send ``packet``, log the returned row, and ``reset()``
when an init datagram restarts the drive; when the server stops, ``fade_out`` gives
the datagrams that take the platform back to neutral. The cue is computed by the same
compiled ``cue_step`` as ``singletrack cue``, so the live cue equals the offline
cue of the server's log bit for bit.

Cue datagram: the 24-byte header of every datagram (kind ``KIND_CUE``, seq and
flags of the output datagram of the same step, layout = CRC-32 of the cue field
names, count = steps since the last reset) and 25 little-endian float64 (CUE_FIELDS):
time_s, the head's pose, the six legs, the head's velocity, the upper-joint
centroid's displacement and velocity, and the platform's body rates.
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from ..motion.cue import CUE_COLUMNS, N_POSE_LEGS, Cue, head_position
from . import protocol as pr

KIND_CUE = 8
#: The cue row's columns the datagram carries, in order (docs/protocol.md#motion-cue-datagram-serve-motion).
CUE_FIELDS: tuple[str, ...] = (
    CUE_COLUMNS[:N_POSE_LEGS]
    + ("head_vx_mps", "head_vy_mps", "head_vz_mps")
    + ("centroid_x_m", "centroid_y_m", "centroid_z_m", "centroid_vx_mps", "centroid_vy_mps", "centroid_vz_mps")
    + ("platform_roll_rate_dps", "platform_pitch_rate_dps", "platform_yaw_rate_dps")
)
_CUE_INDEX = np.array([CUE_COLUMNS.index(n) for n in CUE_FIELDS])
CUE_LAYOUT_CRC = zlib.crc32(";".join(CUE_FIELDS).encode("utf-8")) & 0xFFFFFFFF
CUE_SIZE = pr.HEADER_SIZE + 8 * len(CUE_FIELDS)


class CueHook:
    """A live cue for one server: ``columns`` are logged, ``packet`` is sent."""

    #: the log's names for the cue row (prefixed: the log already has an output ``time_s``)
    columns = tuple(f"cue_{name}" for name in CUE_COLUMNS)

    def __init__(self, platform, vehicle, dt: float, cueing: str = "classical"):
        from ..motion.mpc import MpcCue

        kind = MpcCue if cueing == "mpc" else Cue
        self.cue = kind(dt, platform, head_position(vehicle), float(vehicle.get("environment.gravity_mps2")))
        self.platform = self.cue.platform
        self.packet = bytearray(CUE_SIZE)
        self._values = np.frombuffer(self.packet, dtype="<f8", count=len(CUE_FIELDS), offset=pr.HEADER_SIZE)
        self.steps = 0

    def step(self, outputs: np.ndarray, seq: int, flags: int) -> np.ndarray:
        """The cue row of this step's output row; ``packet`` then holds its datagram."""
        row = self.cue.step(outputs)
        self.steps += 1
        pr.HEADER.pack_into(
            self.packet,
            0,
            pr.MAGIC,
            pr.PROTOCOL_VERSION,
            KIND_CUE,
            seq & 0xFFFFFFFF,
            flags,
            CUE_LAYOUT_CRC,
            self.steps & 0xFFFFFFFF,
        )
        self._values[:] = row[_CUE_INDEX]
        return row

    @property
    def values(self) -> np.ndarray:
        """The values of ``packet`` (a view): the server checks them before sending."""
        return self._values

    def reset(self) -> None:
        self.cue.reset()
        self.steps = 0

    def fade_out(self, row: np.ndarray, seq: int, flags: int):
        """The server stops: the datagrams (``packet``, one per yield, ``count`` going on) that
        take the last pose back to neutral over the cue's hold, on copies of the last output
        row with its time going on (the car is no longer followed); none if the cue never
        stepped (the platform is at neutral). A non-finite row ends it."""
        if self.steps == 0:
            return
        from ..motion.cue import _T, HOLD_S

        self.cue.fade_out()
        y = np.array(row, dtype=np.float64)
        dt = self.cue.dt
        for _ in range(int(math.ceil(HOLD_S / dt - 1e-9)) + 1):
            y[_T] += dt
            self.step(y, seq, flags)
            if not np.isfinite(self._values).all():
                return
            yield self.packet


def make_cue_hook(motion: str | None, vehicle, dt: float, cueing: str = "classical") -> CueHook | None:
    """``None`` without ``--motion``; ``motion`` is a platform file or '' for the built-in one;
    ``cueing`` classical (the washout) or mpc (the optimal cueing)."""
    if motion is None:
        return None
    return CueHook(motion or None, vehicle, dt, cueing)


def decode_cue(buf) -> tuple[pr.Header, np.ndarray]:
    """Header and the values (CUE_FIELDS) of a cue datagram."""
    return pr.decode_header(buf), np.frombuffer(buf, dtype="<f8", count=len(CUE_FIELDS), offset=pr.HEADER_SIZE)
