"""The emulated V2X chain in one process, for the lockstep simulator: the RSU emulator's
encoder straight into the receiver core, no socket. The lockstep thereby judges the same
documents the full graph does (the same SPATEM bytes, the same decoding, rounding, clock
correction, revision unwrap and trust), at the channel's delivery times. What it leaves
out is the socket: the delivery has no loopback latency, so the measured clock offset is
the RSU's exactly (plus the message time's millisecond floor)."""
from __future__ import annotations

from eco_common.spat_codec import SpatDocument

from v2x_bridge.receiver import Received, V2xReceiver
from v2x_bridge.rsu import RsuConfig, rsu_encode

SENDER = 'lockstep:0'


class V2xLink:
    def __init__(self, rsu: RsuConfig, receiver: V2xReceiver):
        self.rsu = rsu
        self.receiver = receiver
        self._encoder = rsu.encoder()
        self.last: Received | None = None

    def carry(self, doc: SpatDocument, now: float) -> SpatDocument | None:
        """The document the bridge would publish for `doc` delivered at `now`, or None
        (`last` says why)."""
        self.last = self.receiver.on_datagram(rsu_encode(doc, self.rsu, self._encoder), SENDER, now)
        return self.last.document
