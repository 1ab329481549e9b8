"""The RSU emulator's sender, ROS-free: spat_sim's documents as SPATEM datagrams over UDP.

spat_sim_node uses it when its `v2x_transport` is etsi_spatem (or j2735, with the user's
ASN.1): each document the V2X
channel delivers (after its loss, latency and jitter: the degradation acts on the
datagrams) is encoded (v2x_bridge.formats) and sent to the bridge's address. The RSU's clock
can be set behind the bench's (`clock_offset_s`), to emulate a receiver clock that is off:
the message and event times are sent as that clock reads them.
"""
from __future__ import annotations

import socket
from dataclasses import dataclass, replace

from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument

from v2x_bridge.formats import encoder_for
from v2x_bridge.receiver import DEFAULT_PORT
from v2x_bridge.spatem import EncodeError

# how spat_sim's SPaT leaves it: ros publishes /spat itself; etsi_spatem and j2735 go
# through the RSU emulator, UDP and a v2x_bridge_node (the card's scenario.v2x.transport)
V2X_TRANSPORTS = ('ros', 'etsi_spatem', 'j2735')


def shifted(doc: SpatDocument, dt: float) -> SpatDocument:
    """The document with every time moved by dt (s)."""
    def event(e: SignalEvent) -> SignalEvent:
        return SignalEvent(e.state, e.start + dt, e.min_end + dt, e.max_end + dt,
                           e.likely_end + dt)
    return replace(doc, stamp=doc.stamp + dt, groups=tuple(
        SignalGroup(g.id, tuple(event(e) for e in g.events)) for g in doc.groups))


@dataclass(frozen=True)
class RsuConfig:
    address: str = '127.0.0.1'
    port: int = DEFAULT_PORT
    station_id: int = 1001
    clock_offset_s: float = 0.0  # the RSU's clock reads this much less than the bench's
    format: str = 'etsi_spatem'
    j2735_asn1: tuple[str, ...] = ()  # format j2735: the ASN.1 files (the user's)

    def encoder(self):
        return encoder_for(self.format, self.station_id, self.j2735_asn1)


def rsu_encode(doc: SpatDocument, config: RsuConfig, encoder) -> bytes:
    """The datagram the emulated RSU sends for `doc`: its times as the RSU's clock reads
    them, in `encoder`'s format (`config.encoder()`)."""
    told = shifted(doc, -config.clock_offset_s) if config.clock_offset_s else doc
    return encoder.encode(told)


class RsuEmulator:
    def __init__(self, config: RsuConfig):
        self.config = config
        self.sent = 0
        self.failed = 0
        self.last_error = ''
        self._encoder = config.encoder()
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def encode(self, doc: SpatDocument) -> bytes:
        return rsu_encode(doc, self.config, self._encoder)

    def send(self, doc: SpatDocument) -> bool:
        """Encode and send one document; False (counted, `last_error` says why) when the
        document cannot be carried or the datagram cannot be sent."""
        try:
            self._socket.sendto(self.encode(doc), (self.config.address, self.config.port))
        except (EncodeError, OSError) as err:
            self.failed += 1
            self.last_error = str(err)
            return False
        self.sent += 1
        return True

    def close(self) -> None:
        self._socket.close()
