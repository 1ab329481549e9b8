"""spat_sim_node as the RSU emulator (v2x_transport: etsi_spatem), with real DDS and a real
UDP socket into a real v2x_bridge_node: it sends SPATEM and publishes no /spat itself; the
bridge measures the RSU clock's offset and the documents come out where spat_sim put them.
Run via netns-run (the suite does)."""
from __future__ import annotations

import json

import pytest
import rclpy
from eco_common.testing import free_udp_port, spin_for
from eco_common.topics import SPAT, V2X_STATUS, qos_for
from rclpy.parameter import Parameter
from spat_sim.node import SpatSimNode
from std_msgs.msg import String
from v2x_bridge.node import V2xBridgeNode

from eco_common import spat_codec as codec

pytestmark = pytest.mark.multiprocess


class Probe:
    def __init__(self, context, add):
        self.node = add(rclpy.create_node('rsu_probe', context=context))
        self.spat = []
        self.status = []
        self.node.create_subscription(String, SPAT, lambda m: self.spat.append(
            codec.decode(m.data)), qos_for(SPAT))
        self.node.create_subscription(String, V2X_STATUS, lambda m: self.status.append(
            json.loads(m.data)), qos_for(V2X_STATUS))

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9




def bridge(context, add, port):
    return add(V2xBridgeNode(context=context, parameter_overrides=[
        Parameter('port', value=port), Parameter('status_period_s', value=0.2)]))


def test_the_rsu_emulator_sends_spatem_and_publishes_no_spat_itself(ros):
    context, executor, add = ros
    probe = Probe(context, add)
    port = free_udp_port()
    anchor = probe.now()
    spat_sim = add(SpatSimNode(context=context, parameter_overrides=[
        Parameter('v2x_transport', value='etsi_spatem'), Parameter('rsu_port', value=port),
        Parameter('rsu_clock_offset_s', value=0.8), Parameter('anchor', value='absolute'),
        Parameter('cycle_start', value=anchor)]))
    spin_for(executor, 0.5)
    assert spat_sim.publisher is None and not probe.spat  # nothing on /spat without a bridge
    bridge(context, add, port)
    spin_for(executor, 3.0)
    assert len(probe.spat) >= 15
    status = probe.status[-1]
    # the RSU's clock reads 0.8 s behind: the bridge measures that (plus loopback latency)
    assert 0.8 <= status['clock_offset_s'] < 0.85, status
    assert abs(status['clock_correction_s'] - status['clock_offset_s']) <= 0.05
    # the corrected documents are the emulator's own, within TimeMark's 0.1 s resolution
    last = probe.spat[-1]
    red = last.group(1).events[0]
    assert red.state == 'red'
    assert red.likely_end == pytest.approx(anchor + spat_sim.generator.plan.red_s, abs=0.1)
