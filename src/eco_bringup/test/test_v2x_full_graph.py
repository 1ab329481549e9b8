"""The whole V2X chain through the full graph (eco-run, issue 24): spat_sim_node as the RSU
sending ETSI SPATEM over UDP, v2x_bridge_node decoding it into /spat, the optimization
planner and the tracker driving from it. The card's RSU clock reads 0.8 s behind the
vehicle's; the bridge must measure and correct that, or the car would meet each phase
change 0.8 s early."""
from __future__ import annotations

import json
import math
import sys

import pytest
from eco_bag.bag_check import check_mcap
from eco_bringup.outcome import Exit
from eco_bringup.run_cli import REQUIRED_TOPICS
from eco_bringup.sim.sweep_cli import shipped_card
from eco_bringup.testing import run_tail
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from eco_common import spat_codec

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']
# what a bridge may refuse while the chain starts: the first datagrams wait in the socket
# while the bridge comes up, so their delivery looks like a clock further off than 1 s,
# and a correction settling on the true offset makes one stamp step back
STARTUP_REASONS = {'clock_offset', 'spat_stamp_back'}


def _messages(bag, topics):
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, ros in reader.iter_decoded_messages(topics=topics):
            yield channel.topic, message.log_time * 1e-9, ros


@pytest.mark.timeout(300)
def test_the_v2x_card_passes_through_spatem_udp_and_the_bridge(isolated_net, tmp_path):
    run_dir = tmp_path / 'run'
    result = isolated_net.run([*ECO_RUN, shipped_card('v2x-spatem'), '--run-dir',
                               str(run_dir)], timeout=280)
    assert result.returncode == Exit.PASS, run_tail(run_dir, result.stdout + result.stderr)
    bag = run_dir / 'run.mcap'
    info = check_mcap(bag, (*REQUIRED_TOPICS, '/v2x/raw', '/v2x/status'))
    assert info.ok, info.problems
    raw, spat, status = [], [], []
    for topic, _t, msg in _messages(bag, ['/v2x/raw', '/spat', '/v2x/status']):
        if topic == '/v2x/raw':
            raw.append(bytes(msg.data))
        elif topic == '/spat':
            spat.append(spat_codec.decode(msg.data))
        else:
            status.append(json.loads(msg.data))
    # one publisher of /spat, the bridge: every document names the emulated station
    assert spat and {d.source for d in spat} == {'etsi_spatem station 1001 from 127.0.0.1'}
    assert len(raw) >= len(spat) > 300
    last = status[-1]
    assert set(last['rejected']) <= STARTUP_REASONS, last
    assert sum(last['rejected'].values()) <= 10, last
    # the last status (1 Hz) is up to a second older than the last document
    assert len(spat) - 15 <= last['accepted'] <= len(spat) and last['fault'] == ''
    # the 0.8 s the RSU's clock is behind, measured (plus the loopback's delivery) and
    # corrected: the documents' reds are where spat_sim put them in the vehicle's time
    assert 0.8 <= last['clock_offset_s'] < 0.85, last
    assert abs(last['clock_correction_s'] - last['clock_offset_s']) <= 0.05, last
    report = json.loads((run_dir / 'report.json').read_text())
    g = report['indicators']['G']['value']
    assert g is not None and math.isfinite(g), report['indicators']
