"""The live motion cue: one ``motion.Cue`` step per server tick, packed into the
cue datagram (docs/protocol.md, "Motion cue datagram").

The hook is what ``serve --motion`` (and ``drive --motion``) add to a loop: create
it from the options with ``make_cue_hook``, call ``step(outputs, seq, flags)`` once
per step after the model, send ``packet``, log the returned row, and ``reset()``
when an init datagram restarts the drive. The cue is computed by the same
compiled ``cue_step`` as ``singletrack cue``, so the live cue equals the offline
cue of the server's log bit for bit.

Cue datagram: the 24-byte header of every datagram (kind ``KIND_CUE``, seq and
flags of the output datagram of the same step, layout = CRC-32 of the cue field
names, count = steps since the last reset) and 13 little-endian float64: time_s,
surge_m, sway_m, heave_m, roll_deg, pitch_deg, yaw_deg, leg1_m ... leg6_m.
"""

from __future__ import annotations

import zlib

import numpy as np

from ..motion.cue import CUE_COLUMNS, N_POSE_LEGS, Cue, head_position
from . import protocol as pr

KIND_CUE = 8
CUE_FIELDS: tuple[str, ...] = CUE_COLUMNS[:N_POSE_LEGS]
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
        self._values[:] = row[:N_POSE_LEGS]
        return row

    @property
    def values(self) -> np.ndarray:
        """The 13 values of ``packet`` (a view): the server checks them before sending."""
        return self._values

    def reset(self) -> None:
        self.cue.reset()
        self.steps = 0


def make_cue_hook(motion: str | None, vehicle, dt: float, cueing: str = "classical") -> CueHook | None:
    """``None`` without ``--motion``; ``motion`` is a platform file or '' for the built-in one;
    ``cueing`` classical (the washout) or mpc (the optimal cueing)."""
    if motion is None:
        return None
    return CueHook(motion or None, vehicle, dt, cueing)


def decode_cue(buf) -> tuple[pr.Header, np.ndarray]:
    """Header and the 13 values of a cue datagram."""
    return pr.decode_header(buf), np.frombuffer(buf, dtype="<f8", count=len(CUE_FIELDS), offset=pr.HEADER_SIZE)
