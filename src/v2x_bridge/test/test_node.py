"""v2x_bridge_node in-process with real DDS and a real UDP socket: the whole chain from
spat_sim_node's RSU emulator, bad datagrams counted by name without a crash, every datagram
on /v2x/raw byte for byte, and a port that cannot be bound refused in one line. Run via
netns-run (the suite does)."""
from __future__ import annotations

import json
import random
import socket
import subprocess
import sys

import pytest
import rclpy
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from eco_common.testing import free_udp_port, spin_for
from eco_common.topics import SPAT, V2X_RAW, V2X_STATUS, qos_for
from eco_common.v2x_raw import parse_label
from rclpy.parameter import Parameter
from std_msgs.msg import String, UInt8MultiArray
from v2x_bridge.node import V2xBridgeNode
from v2x_bridge.spatem import encode_spatem

from eco_common import spat_codec as codec

pytestmark = pytest.mark.multiprocess


class Probe:
    def __init__(self, context, add):
        self.node = add(rclpy.create_node('v2x_probe', context=context))
        self.spat: list[SpatDocument] = []
        self.raw: list = []
        self.status: list[dict] = []
        self.node.create_subscription(String, SPAT, lambda m: self.spat.append(
            codec.decode(m.data)), qos_for(SPAT))
        self.node.create_subscription(UInt8MultiArray, V2X_RAW, lambda m: self.raw.append(
            parse_label(m.layout.dim[0].label, bytes(m.data))), qos_for(V2X_RAW))
        self.node.create_subscription(String, V2X_STATUS, lambda m: self.status.append(
            json.loads(m.data)), qos_for(V2X_STATUS))

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9




def document(base: float, stamp: float, revision: int = 0,
             intersection: int = 1) -> SpatDocument:
    """The schedule that began at `base` (the test's start), told at `stamp`: every
    document of a test tells the same one (a consistent source: one revision)."""
    red = SignalEvent('red', base - 5.0, base + 20.0, base + 26.0, base + 22.0)
    green = SignalEvent('green', base + 20.0, base + 40.0, base + 40.0, base + 40.0)
    return SpatDocument(intersection, revision, stamp, 160.0, (SignalGroup(1, (red, green)),))


def garbage(seed: int, size: int) -> bytes:
    draw = random.Random(seed)
    return bytes(draw.getrandbits(8) for _ in range(size))


def bridge(context, add, port, **extra):
    overrides = [Parameter('port', value=port), Parameter('status_period_s', value=0.2),
                 *(Parameter(k, value=v) for k, v in extra.items())]
    return add(V2xBridgeNode(context=context, parameter_overrides=overrides))


def test_datagrams_become_spat_and_bad_ones_are_counted_by_name(ros):
    context, executor, add = ros
    probe = Probe(context, add)
    base = probe.now()
    port = free_udp_port()
    node = bridge(context, add, port, clock_mode='none')
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    good = encode_spatem(document(base, probe.now()), 7)
    attacks = {
        'truncated': good[:len(good) // 2],
        'oversized': good + bytes(3000),
        'wrong_message_id': bytes([2, 2]) + good[2:],         # a CAM's header
        'wrong_intersection': encode_spatem(document(base, probe.now(), intersection=9), 7),
        # a SPATEM header and 40 random bytes that decode into an invalid ENUMERATED
        'undecodable': bytes([2, 4, 0, 0, 0, 7]) + garbage(9, 40),
        'trailing_bytes': good + bytes(4),
    }
    sent = []
    for data in attacks.values():
        sender.sendto(data, ('127.0.0.1', port))
        sent.append(data)
        spin_for(executor, 0.05)

    def send_good():
        data = encode_spatem(document(base, probe.now()), 7)
        sender.sendto(data, ('127.0.0.1', port))
        sent.append(data)

    spin_for(executor, 1.5, every=send_good, period=0.1)
    spin_for(executor, 0.5)
    sender.close()
    assert len(probe.spat) >= 10
    assert all(d.source == 'etsi_spatem station 7 from 127.0.0.1' for d in probe.spat)
    rejected = probe.status[-1]['rejected']
    for reason in attacks:
        assert rejected.get(reason) == 1, (reason, rejected)
    # every datagram, good or bad, is on /v2x/raw as it was received, in order; of an
    # oversized one, what the socket took: the limit + 1 bytes, refused again alike
    limit = node.values['max_datagram_bytes']
    assert [r.data for r in probe.raw] == [d[:limit + 1] for d in sent]
    assert all(r.format == 'etsi_spatem' and r.sender.startswith('127.0.0.1:')
               for r in probe.raw)
    assert probe.status[-1]['accepted'] == len(probe.spat) == node.published
    assert node._thread.is_alive()


def test_a_second_station_holds_spat_back(ros):
    context, executor, add = ros
    probe = Probe(context, add)
    base = probe.now()
    port = free_udp_port()
    bridge(context, add, port, clock_mode='none', clear_after_s=0.5)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    station = {'id': 7}

    def send():
        sender.sendto(encode_spatem(document(base, probe.now()), station['id']),
                      ('127.0.0.1', port))

    spin_for(executor, 0.6, every=send, period=0.1)
    before = len(probe.spat)
    station['id'] = 8   # an impostor (or a second RSU) for the same intersection
    spin_for(executor, 0.6, every=send, period=0.1)
    assert len(probe.spat) <= before + 1
    assert 'spat_source_changed' in probe.status[-1]['rejected'] or \
        'source_fault' in probe.status[-1]['rejected']
    sender.close()


def test_a_port_in_use_is_one_line_and_exit_2():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(('127.0.0.1', 0))
        port = taken.getsockname()[1]
        run = subprocess.run(
            [sys.executable, '-m', 'v2x_bridge.node', '--ros-args', '-p', f'port:={port}'],
            capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stderr
    assert 'Traceback' not in run.stderr + run.stdout
    assert f'cannot listen on udp 127.0.0.1:{port}' in run.stderr + run.stdout
