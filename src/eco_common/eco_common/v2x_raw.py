"""The V2X bridge's raw datagrams as the bag keeps them, ROS-free.

v2x_bridge_node publishes every UDP datagram it receives on /v2x/raw
(std_msgs/UInt8MultiArray) before decoding it, good or bad, so a bag holds what the OBU
sent beside the /spat it became: eco-replay can send the datagrams to a bridge again and
eco-replan can decode them again. `data` is the datagram, byte for byte; the one layout
dimension's label says what it is, where from and when it arrived:
    '<format> from <host>:<port> at <receive time, ns>'
(format: etsi_spatem or j2735; the receive time is the bridge's clock, ROS time).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

FORMATS = ('etsi_spatem', 'j2735')
_LABEL = re.compile(r'^(?P<format>[a-z0-9_]+) from (?P<sender>\S+) at (?P<ns>-?\d+)$')


class RawLabelError(ValueError):
    """A /v2x/raw label that does not follow the format."""


@dataclass(frozen=True)
class RawDatagram:
    data: bytes
    format: str
    sender: str           # 'host:port'
    receive_ns: int       # the bridge's clock at reception (ROS time, ns)

    @property
    def receive_t(self) -> float:
        return self.receive_ns * 1e-9

    def label(self) -> str:
        return f'{self.format} from {self.sender} at {self.receive_ns}'


def parse_label(label: str, data: bytes) -> RawDatagram:
    match = _LABEL.match(label)
    if match is None or match['format'] not in FORMATS:
        raise RawLabelError(f'not a /v2x/raw label: {label[:80]!r}')
    return RawDatagram(bytes(data), match['format'], match['sender'], int(match['ns']))
