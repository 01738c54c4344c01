"""Binary UDP datagrams of the cockpit server, built from ``singletrack.signals``.

Every datagram starts with the same 24-byte little-endian header::

    offset size type    field
    0      4    char[4] magic  b"STRK"
    4      2    uint16  version (PROTOCOL_VERSION)
    6      2    uint16  kind (KIND_INPUT, KIND_OUTPUT, KIND_INIT, KIND_INIT_ACK, ...)
    8      4    uint32  seq    (input: the client's number; output: the seq of the input it answers)
    12     4    uint32  flags  (FLAG_* below)
    16     4    uint32  layout (CRC-32 of the signal names and units: both ends use the same list)
    20     4    uint32  count  (output: bad datagrams received so far; else 0)

followed by float64 values, 8-byte aligned. The payloads are the signal
tables themselves (``INPUTS`` for inputs, ``OUTPUTS`` for outputs, in table
order), so the packet, the CSV columns and the FMU variables cannot disagree.
``docs/protocol.md`` lists every byte offset; ``layout_table()`` prints them.
"""

from __future__ import annotations

import functools
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from ..addresses import AddressError, parse_address  # noqa: F401  (re-exported: protocol.parse_address)
from ..inputs import INITIAL_KEYS, INITIAL_RANGES, initial_value_problem
from ..params import parameter_digest  # noqa: F401  (re-exported: protocol.parameter_digest)
from ..signals import INPUT_NAMES, INPUTS, OUTPUT_NAMES, OUTPUTS

MAGIC = b"STRK"
#: 2: sessions, refusal and bye; 3: outputs only to an owner that keeps talking, keepalive;
#: 4: road_friction_front and road_friction_rear at the end of the input and init datagrams.
PROTOCOL_VERSION = 4
#: Versions whose datagrams a server takes. Version 3's input and init datagrams are two values
#: shorter and its layout CRC is another: a version 3 client is told so, not misread
#: (docs/protocol.md "Versions"). A version 4 client that sends 0 there drives as before.
ACCEPTED_VERSIONS = (4,)

KIND_INPUT = 1
KIND_OUTPUT = 2
KIND_INIT = 3
KIND_INIT_ACK = 4
KIND_REFUSED = 5
KIND_BYE = 6
KIND_KEEPALIVE = 7
KIND_NAMES = {
    KIND_INPUT: "input",
    KIND_OUTPUT: "output",
    KIND_INIT: "init",
    KIND_INIT_ACK: "init-ack",
    KIND_REFUSED: "refusal",
    KIND_BYE: "bye",
    KIND_KEEPALIVE: "keepalive",
}

# Refusal reasons (the refusal datagram's ``reason``)
REFUSED_BUSY = 1  # another client owns the session
REFUSED_NO_SESSION = 2  # no session: send an init datagram first
REFUSAL_NAMES = {REFUSED_BUSY: "busy", REFUSED_NO_SESSION: "no-session"}
#: Refusal datagrams the server sends at most: REFUSAL_BURST at once, then REFUSALS_PER_S a second.
REFUSALS_PER_S = 20
REFUSAL_BURST = 20
#: Internal clock: outputs stream to the owner for this long [s of server time] after its last input
#: or keepalive datagram, then stop until it talks again (an init alone opens no stream).
STREAM_GRACE_S = 0.5
#: How often a client that watches without driving should send a keepalive [s] (well inside the grace).
KEEPALIVE_EVERY_S = 0.1

# Input flags
FLAG_SEQUENCED = 1 << 0  # lockstep client: the server steps only seq = last + 1, answers a repeat of last again
FLAG_HOLD = 1 << 1  # pause: no step, the car and its time hold; the last output is sent again (FLAG_HELD)
# Output flags
FLAG_INPUT_LOST = 1 << 0  # watchdog active: the safe-stop inputs were applied, not the cockpit's
FLAG_BAD_INPUT = 1 << 1  # at least one bad datagram arrived since the previous output
FLAG_REPEAT = 1 << 2  # an answer sent again for a repeated sequenced input (no step taken)
FLAG_NO_NEW_INPUT = 1 << 3  # internal clock: no new input since the previous step (last one held)
FLAG_LATE = 1 << 4  # internal clock: this step started more than one dt after its deadline
FLAG_SAFE_RESET = 1 << 5  # the step gave a non-finite value: this row is the car reset to rest instead
FLAG_HELD = 1 << 6  # paused by FLAG_HOLD: no step was taken, this is the last step's row again
FLAG_FADE_OUT = 1 << 7  # cue datagram only: the server stops, the cue fades to neutral (no step taken)
# Init flags
FLAG_WANT_OUTPUTS = 1 << 0  # the owner gets the outputs even when the server sends them to --send
# Init-ack flags
FLAG_REJECTED = 1 << 0  # the init datagram could not be used (see the server's log)
FLAG_INTERNAL_CLOCK = 1 << 1  # the server steps on its own clock (a cockpit must stream in real time)

HEADER = struct.Struct("<4sHHIIII")
HEADER_SIZE = HEADER.size  # 24

#: Initial-condition fields of an init datagram, the scenario's [initial] keys in a fixed order.
INIT_FIELDS: tuple[str, ...] = ("vx_mps", "vy_mps", "yaw_rate_dps", "x_m", "y_m", "heading_deg", "gear")
assert set(INIT_FIELDS) == set(INITIAL_KEYS)

N_IN = len(INPUTS)
N_OUT = len(OUTPUTS)
INPUT_SIZE = HEADER_SIZE + 8 * N_IN
OUTPUT_SIZE = HEADER_SIZE + 8 * N_OUT
INIT_SIZE = HEADER_SIZE + 8 * (N_IN + len(INIT_FIELDS))
INIT_ACK = struct.Struct("<d8s8s")  # dt [s], parameter digest (vehicle + variant), model-code digest
INIT_ACK_SIZE = HEADER_SIZE + INIT_ACK.size
REFUSAL = struct.Struct("<IId")  # reason, 0 (padding), retry_after_s
REFUSAL_SIZE = HEADER_SIZE + REFUSAL.size
BYE_SIZE = HEADER_SIZE
KEEPALIVE_SIZE = HEADER_SIZE
SIZE_OF_KIND = {
    KIND_INPUT: INPUT_SIZE,
    KIND_OUTPUT: OUTPUT_SIZE,
    KIND_INIT: INIT_SIZE,
    KIND_INIT_ACK: INIT_ACK_SIZE,
    KIND_REFUSED: REFUSAL_SIZE,
    KIND_BYE: BYE_SIZE,
    KIND_KEEPALIVE: KEEPALIVE_SIZE,
}
MAX_DATAGRAM = 2048


def _layout_crc() -> int:
    """CRC-32 over the names and units of both signal tables, so that a client
    built from a different signal list is told apart instead of misread."""
    text = (
        ";".join(f"{s.name}:{s.unit}" for s in INPUTS)
        + "|"
        + ";".join(f"{s.name}:{s.si_unit}:{s.edge_scale!r}" for s in OUTPUTS)
    )
    return zlib.crc32(text.encode("utf-8")) & 0xFFFFFFFF


LAYOUT_CRC = _layout_crc()


@dataclass(frozen=True)
class Header:
    magic: bytes
    version: int
    kind: int
    seq: int
    flags: int
    layout: int
    count: int


def pack_header(buf, kind: int, seq: int, flags: int = 0, count: int = 0) -> None:
    HEADER.pack_into(buf, 0, MAGIC, PROTOCOL_VERSION, kind, seq & 0xFFFFFFFF, flags, LAYOUT_CRC, count & 0xFFFFFFFF)


def check_header(buf, n: int) -> tuple[int, int, int, str | None]:
    """(kind, seq, flags, reason) of a received datagram of n bytes; reason is
    None for a usable header, else why the datagram is dropped."""
    if n < HEADER_SIZE:
        return 0, 0, 0, f"size {n} bytes: shorter than the {HEADER_SIZE}-byte header"
    magic, version, kind, seq, flags, layout, _count = HEADER.unpack_from(buf, 0)
    if magic != MAGIC:
        return kind, seq, flags, f"magic {magic!r}: expected {MAGIC!r}"
    if version not in ACCEPTED_VERSIONS:
        taken = ", ".join(str(v) for v in ACCEPTED_VERSIONS)
        return kind, seq, flags, f"version {version}: this server takes version {taken} (docs/protocol.md)"
    if layout != LAYOUT_CRC:
        return kind, seq, flags, f"layout {layout:#010x}: expected {LAYOUT_CRC:#010x} (different signal list)"
    size = SIZE_OF_KIND.get(kind)
    if size is None:
        return kind, seq, flags, f"kind {kind}: unknown (known: {', '.join(f'{k}={v}' for k, v in KIND_NAMES.items())})"
    if n != size:
        return kind, seq, flags, f"size {n} bytes: a {KIND_NAMES[kind]} datagram has {size}"
    return kind, seq, flags, None


def encode_input(seq: int, u, flags: int = 0) -> bytes:
    """An input datagram: the 16 cockpit inputs of docs/reference/inputs-outputs.md#inputs (float64, table order)."""
    buf = bytearray(INPUT_SIZE)
    pack_header(buf, KIND_INPUT, seq, flags)
    np.frombuffer(buf, dtype="<f8", count=N_IN, offset=HEADER_SIZE)[:] = u
    return bytes(buf)


def encode_init(seq: int, u0, initial: dict[str, float] | None = None, flags: int = 0) -> bytes:
    """An init datagram: inputs at t = 0 and the [initial] conditions (0 where not given).

    The server rebuilds its initial state from them exactly as an offline run
    does, so a client can reproduce any scenario's start. ``flags``: FLAG_WANT_OUTPUTS.
    """
    initial = initial or {}
    buf = bytearray(INIT_SIZE)
    pack_header(buf, KIND_INIT, seq, flags)
    vals = np.frombuffer(buf, dtype="<f8", count=N_IN + len(INIT_FIELDS), offset=HEADER_SIZE)
    vals[:N_IN] = u0
    vals[N_IN:] = [float(initial.get(k, 0.0)) for k in INIT_FIELDS]
    return bytes(buf)


def decode_init(buf) -> tuple[np.ndarray, dict[str, float]]:
    vals = np.frombuffer(buf, dtype="<f8", count=N_IN + len(INIT_FIELDS), offset=HEADER_SIZE).copy()
    return vals[:N_IN], {k: float(v) for k, v in zip(INIT_FIELDS, vals[N_IN:], strict=True)}


def check_initial(initial: dict[str, float]) -> str | None:
    """Why an init datagram's initial conditions cannot be used, or None (the
    ranges of a scenario's [initial] table, ``inputs.INITIAL_RANGES``)."""
    for k in INITIAL_RANGES:
        problem = initial_value_problem(k, initial[k])
        if problem is not None:
            return f"initial {k} = {initial[k]!r}: {problem}"
    return None


def encode_init_ack(
    seq: int, dt: float, digest: bytes, code: bytes, rejected: bool = False, internal: bool = False
) -> bytes:
    buf = bytearray(INIT_ACK_SIZE)
    pack_header(buf, KIND_INIT_ACK, seq, (FLAG_REJECTED if rejected else 0) | (FLAG_INTERNAL_CLOCK if internal else 0))
    INIT_ACK.pack_into(buf, HEADER_SIZE, dt, digest[:8], code[:8])
    return bytes(buf)


def decode_init_ack(buf) -> tuple[float, bytes, bytes]:
    """(dt, parameter digest, model-code digest) of an init-ack."""
    return INIT_ACK.unpack_from(buf, HEADER_SIZE)


def encode_refusal(seq: int, reason: int, retry_after_s: float = 0.0) -> bytes:
    """Why a datagram of ``seq`` was not taken (REFUSED_*), and for REFUSED_BUSY in how many
    seconds the current session times out if its owner stays quiet."""
    buf = bytearray(REFUSAL_SIZE)
    pack_header(buf, KIND_REFUSED, seq)
    REFUSAL.pack_into(buf, HEADER_SIZE, reason, 0, retry_after_s)
    return bytes(buf)


def decode_refusal(buf) -> tuple[int, float]:
    """(reason, retry_after_s) of a refusal datagram."""
    reason, _pad, retry = REFUSAL.unpack_from(buf, HEADER_SIZE)
    return reason, retry


def encode_bye(seq: int) -> bytes:
    """The owner ends its session (header only)."""
    buf = bytearray(BYE_SIZE)
    pack_header(buf, KIND_BYE, seq)
    return bytes(buf)


def encode_keepalive(seq: int) -> bytes:
    """The owner wants the outputs to keep coming without sending inputs (header only)."""
    buf = bytearray(KEEPALIVE_SIZE)
    pack_header(buf, KIND_KEEPALIVE, seq)
    return bytes(buf)


def decode_header(buf) -> Header:
    return Header(*HEADER.unpack_from(buf, 0))


def input_values(buf) -> np.ndarray:
    """The 16 inputs of an input datagram (a view, float64)."""
    return np.frombuffer(buf, dtype="<f8", count=N_IN, offset=HEADER_SIZE)


def output_values(buf) -> np.ndarray:
    """The docs/reference/inputs-outputs.md#outputs columns of an output datagram (a view, float64, edge units)."""
    return np.frombuffer(buf, dtype="<f8", count=N_OUT, offset=HEADER_SIZE)


#: The modules whose code decides what one step computes (the server's step path).
MODEL_SOURCES = (
    "vehicle.py",
    "model.py",
    "simulation.py",
    "params.py",
    "signals.py",
    "_jit.py",
    "physics/*.py",
    "models/*.py",
    "records.py",
)


@functools.lru_cache(maxsize=1)
def model_digest() -> bytes:
    """8 bytes that identify the model code: two ends with the same parameters but
    different code (another version, a local edit) give different numbers, and a
    cockpit or a replay can say so instead of reporting a mystery difference."""
    import hashlib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for pattern in MODEL_SOURCES:
        for path in sorted(root.glob(pattern)):
            h.update(path.relative_to(root).as_posix().encode())
            h.update(path.read_bytes())
    return h.digest()[:8]


def layout_table() -> list[tuple[str, int, int, str, str]]:
    """(datagram, offset, size, type, field) rows for docs and tests."""
    rows = []
    head = [
        (0, 4, "char[4]", "magic"),
        (4, 2, "uint16", "version"),
        (6, 2, "uint16", "kind"),
        (8, 4, "uint32", "seq"),
        (12, 4, "uint32", "flags"),
        (16, 4, "uint32", "layout"),
        (20, 4, "uint32", "count"),
    ]
    for kind, names in (("input", INPUT_NAMES), ("output", OUTPUT_NAMES), ("init", INPUT_NAMES + INIT_FIELDS)):
        for off, size, typ, name in head:
            rows.append((kind, off, size, typ, name))
        for i, name in enumerate(names):
            rows.append((kind, HEADER_SIZE + 8 * i, 8, "float64", name))
    for off, size, typ, name in head:
        rows.append(("init-ack", off, size, typ, name))
    rows.append(("init-ack", HEADER_SIZE, 8, "float64", "dt_s"))
    rows.append(("init-ack", HEADER_SIZE + 8, 8, "uint8[8]", "parameter_digest"))
    rows.append(("init-ack", HEADER_SIZE + 16, 8, "uint8[8]", "model_digest"))
    for off, size, typ, name in head:
        rows.append(("refusal", off, size, typ, name))
    rows.append(("refusal", HEADER_SIZE, 4, "uint32", "reason"))
    rows.append(("refusal", HEADER_SIZE + 4, 4, "uint32", "padding"))
    rows.append(("refusal", HEADER_SIZE + 8, 8, "float64", "retry_after_s"))
    for kind in ("bye", "keepalive"):
        for off, size, typ, name in head:
            rows.append((kind, off, size, typ, name))
    return rows
