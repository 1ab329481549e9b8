"""v2x_bridge_node: SPaT datagrams from an OBU (UDP) -> eco_spat/1 on /spat.

Thin: parameters -> the receiver core (v2x_bridge.receiver); a thread blocks on the UDP
socket, stamps each datagram with the node clock on arrival, publishes it as received on
/v2x/raw (the bag keeps it), hands it to the core and publishes the document on /spat. A
rejection is counted by its reason and logged at most once per reason every 5 s; the
counters, the receiver clock's measured offset and the source go out on /v2x/status.
"""
from __future__ import annotations

import json
import socket
import threading

from eco_common.node_main import run_node
from eco_common.params import ParameterError, ParamSpec, declare_all
from eco_common.topics import SPAT, V2X_RAW, V2X_STATUS, qos_for
from eco_common.v2x_raw import FORMATS, RawDatagram
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from std_msgs.msg import MultiArrayDimension, MultiArrayLayout, String, UInt8MultiArray

from eco_common import spat_codec
from v2x_bridge.formats import decoder_for
from v2x_bridge.j2735 import asn1_files_problem
from v2x_bridge.receiver import CLOCK_MODES, DEFAULT_PORT, V2xReceiver, receiver_config

NODE_NAME = 'v2x_bridge'
SOCKET_EXIT = 5   # the UDP port could not be bound


def _group_ids(value) -> str | None:
    if not all(isinstance(g, int) and 0 <= g <= 255 for g in value):
        return 'every signal group id must be an integer in 0..255 (SignalGroupID)'
    return None


PARAMS = (
    ParamSpec('listen_address', '127.0.0.1', 'address the UDP socket binds (the OBU '
              "forwarder's destination); 0.0.0.0: every interface", read_only=True),
    ParamSpec('port', DEFAULT_PORT, 'UDP port of the forwarded SPaT', 1, 65535,
              read_only=True),
    ParamSpec('format', 'etsi_spatem', 'etsi_spatem: ETSI TS 103 301 SPATEM (pycrate); '
              'j2735: SAE J2735 MessageFrame SPaT, compiled from j2735_asn1 (asn1tools)',
              read_only=True, choices=FORMATS),
    ParamSpec('j2735_asn1', [''], 'format j2735: the ASN.1 files of J2735 (SAE licenses '
              'them; the bench cannot ship them)', read_only=True, check=asn1_files_problem),
    ParamSpec('j2735_frame_type', 'MessageFrame', 'format j2735: the frame type',
              read_only=True),
    ParamSpec('j2735_spat_type', 'SPAT', 'format j2735: the SPaT type of the frame value',
              read_only=True),
    ParamSpec('intersection_id', 1, 'the intersection taken from the message (IntersectionID)',
              0, 65535, read_only=True),
    ParamSpec('group_ids', [1], "signal groups of the ego's approach put into the document",
              read_only=True, check=_group_ids),
    ParamSpec('stop_line', 160.0, 'stop line position s (m): SPATEM does not carry it (MAPEM '
              'does); the card gives it', 0.0, 100000.0, read_only=True),
    ParamSpec('max_datagram_bytes', 2048, 'a larger datagram is refused before decoding',
              8, 65507, read_only=True),
    ParamSpec('payload_offset', 0, "bytes of the OBU forwarder's own header before the "
              'message', 0, 1024, read_only=True),
    ParamSpec('clock_mode', 'measured', 'measured: times are moved by the receiver clock '
              "offset measured from the messages' times; none: the vehicle clock is trusted "
              '(GNSS or PTP disciplined); both report the offset', read_only=True,
              choices=CLOCK_MODES),
    ParamSpec('max_clock_offset_s', 1.0, 'a receiver clock further off than this is a fault: '
              'the datagrams are refused (clock_offset)', 0.0, 60.0, read_only=True),
    ParamSpec('max_delivery_s', 1.0, 'a datagram may arrive this much later than its message '
              'time (plus the clock offset) before it is refused', 0.0, 60.0, read_only=True),
    ParamSpec('offset_window', 32, 'datagrams over which the clock offset is the lower '
              'envelope', 1, 10000, read_only=True),
    ParamSpec('clear_after_s', 2.0, 'a second source holds /spat back until this long without '
              'new evidence (eco_common.spat_trust)', 0.1, 60.0, read_only=True),
    ParamSpec('status_period_s', 1.0, 'period of /v2x/status (s)', 0.05, 60.0,
              read_only=True),
)


class V2xBridgeNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__(NODE_NAME, **node_kwargs)
        try:
            self.values = v = declare_all(self, PARAMS)
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as err:
            raise ParameterError(f'invalid parameters: {err}') from None
        self.exit_code = 0
        try:
            self.receiver = V2xReceiver(receiver_config(v), decoder_for(v))
        except ValueError as err:
            raise ParameterError(f'invalid parameters: {err}') from None
        # pycrate's ETSI modules load on first use (~0.1 s, more on a busy host): loaded now,
        # the first datagrams are not stamped late while they wait in the socket
        self.receiver.decoder.load()
        self.format = v['format']
        self.spat_publisher = self.create_publisher(String, SPAT, qos_for(SPAT))
        self.raw_publisher = self.create_publisher(UInt8MultiArray, V2X_RAW, qos_for(V2X_RAW))
        self.status_publisher = self.create_publisher(String, V2X_STATUS, qos_for(V2X_STATUS))
        self.published = 0
        self._lock = threading.Lock()  # the core between the socket thread and the status
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind((v['listen_address'], v['port']))
        except OSError as err:
            self._socket.close()
            raise ParameterError(f'cannot listen on udp {v["listen_address"]}:{v["port"]}: '
                                 f'{err.strerror or err}') from None
        self._socket.settimeout(0.2)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, name='v2x-udp', daemon=True)
        self._thread.start()
        self.create_timer(v['status_period_s'], self._publish_status)
        self.get_logger().info(
            f'{self.format} on udp {v["listen_address"]}:{v["port"]} -> {SPAT}: intersection '
            f'{v["intersection_id"]}, groups {list(v["group_ids"]) or "all"}, clock '
            f'{v["clock_mode"]}')

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _receive(self) -> None:
        limit = self.values['max_datagram_bytes']
        while not self._stop.is_set():
            try:
                data, (host, port) = self._socket.recvfrom(limit + 1)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            try:
                self._on_datagram(data, f'{host}:{port}')
            except _rclpy.RCLError:
                if self._stop.is_set() or not self.context.ok():
                    return  # shutting down: the publishers are gone
                raise

    def _on_datagram(self, data: bytes, sender: str) -> None:
        raw = RawDatagram(data, self.format, sender, self.get_clock().now().nanoseconds)
        self.raw_publisher.publish(UInt8MultiArray(layout=_layout(raw), data=data))
        with self._lock:
            received = self.receiver.on_datagram(data, raw.sender, raw.receive_t)
            line = self.receiver.log_line(received, raw.receive_t)
        if received.document is not None:
            self.spat_publisher.publish(String(data=spat_codec.encode(received.document)))
            with self._lock:  # the status timer reads it from the executor's thread
                self.published += 1
        elif line:
            self.get_logger().warning(line)

    def _publish_status(self) -> None:
        with self._lock:
            status = self.receiver.status(self._now())
            status['published'] = self.published
        self.status_publisher.publish(String(data=json.dumps(status, sort_keys=True)))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self._socket.close()


def _layout(raw: RawDatagram) -> MultiArrayLayout:
    return MultiArrayLayout(dim=[MultiArrayDimension(label=raw.label(), size=len(raw.data),
                                                     stride=len(raw.data))], data_offset=0)


def main(args=None) -> int:
    return run_node(lambda: V2xBridgeNode(), args)


if __name__ == '__main__':
    raise SystemExit(main())
