"""A planner as its own ROS 2 process drives a full-graph run: card planner.plugin external,
the example package (which imports nothing of the bench) started and supervised by eco-run,
its plans checked by the bench's contract before the tracker follows them. About a minute.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

DEFAULT = Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml'
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']


@pytest.mark.timeout(400)
def test_an_external_planner_process_drives_a_run_to_pass(isolated_net, tmp_path):
    run_dir = tmp_path / 'external'
    result = isolated_net.run([*ECO_RUN, str(DEFAULT), '--run-dir', str(run_dir),
                               '--set', 'planner.plugin=external',
                               '--set', 'planner.external.command=eco_external_planner_example'],
                              timeout=380)
    out = result.stdout[-3000:] + result.stderr[-2000:]
    assert result.returncode == 0, out
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert summary['stop_line_crossing_state'] == 'green', out
    assert summary['stop_exit_codes']['external_planner'] == 0, summary['stop_exit_codes']
    status = json.loads((run_dir / 'report.json').read_text())['planner_status']
    assert status['plugins'] == ['external']
    # nearly every published plan was the external planner's own; the bench's fallbacks
    # (before its first plan, a stop it left to the bench) are counted by cause
    assert status['fallbacks'] < 0.1 * status['messages'], status
    assert (run_dir / 'logs' / 'external_planner.log').exists()
