"""Real-time cockpit connection: UDP server (internal or external clock), the
reference cockpit client, run logs and replay, OutSim/OutGauge output.

Packet layouts come from ``singletrack.signals`` (see ``protocol``); the byte
offsets are in docs/protocol.md.
"""

from .protocol import LAYOUT_CRC, PROTOCOL_VERSION

__all__ = ["LAYOUT_CRC", "PROTOCOL_VERSION"]
