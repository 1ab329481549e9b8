"""The CAN trace: frames on the bench transport end up in can.log, candump format, wall clock."""
from __future__ import annotations

import re
import signal
import time

import pytest

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

SENDER = """
import time, can
from dbw_can_bridge.transport import open_bus, resolve_transport
bus = open_bus(resolve_transport())
time.sleep(0.5)
for i in range(20):
    bus.send(can.Message(arbitration_id=0x1B2, data=bytes([i, 1, 2, 3, 4, 5, 6, 7]),
                         is_extended_id=False))
    time.sleep(0.02)
bus.shutdown()
"""


def test_can_frames_are_logged_in_candump_format(isolated_net, tmp_path):
    out = tmp_path / 'bag'
    recorder = isolated_net.popen(isolated_net.python(
        '-m', 'eval_recorder.recorder_node', '--ros-args', '-p', f'output_dir:={out}',
        '-p', 'can_log:=true', '-p', 'topics:=[/none]'),
        stdout=open(tmp_path / 'rec.log', 'w'), stderr=open(tmp_path / 'rec.err', 'w'))
    while not (out / 'metadata.yaml').exists():
        assert recorder.poll() is None, (tmp_path / 'rec.err').read_text()
        time.sleep(0.05)
    time.sleep(0.5)
    before = time.time()
    sent = isolated_net.run(isolated_net.python('-c', SENDER), timeout=30)
    after = time.time()
    assert sent.returncode == 0, sent.stderr
    time.sleep(0.5)
    assert isolated_net.stop(recorder, signal.SIGINT, timeout=20) == 0
    lines = (out / 'can.log').read_text().splitlines()
    frames = [re.fullmatch(r'\((\d+\.\d+)\) (\S+) ([0-9A-F]{3})#([0-9A-F]{16})(?: [RT])?', line)
              for line in lines]
    assert len(frames) == 20 and all(frames), lines[:3]
    assert [f.group(4)[:2] for f in frames] == [f'{i:02X}' for i in range(20)]
    assert all(f.group(3) == '1B2' for f in frames)
    stamps = [float(f.group(1)) for f in frames]
    # wall-clock seconds, the clock of the bag's log_time in full-graph runs
    assert before - 1.0 <= stamps[0] <= stamps[-1] <= after + 1.0
