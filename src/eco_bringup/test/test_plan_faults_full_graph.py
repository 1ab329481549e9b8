"""A third-party planner's five faults in the full graph: the plan contract and the bench's
fallback hold in the real node graph, as they do in the cycle and the lockstep.

A plugin the bench did not write, installed as a distribution on PYTHONPATH, runs the
shipped analytical planner but, call by call, raises, returns NaN, takes 150 ms (past the
node's 80 ms deadline), plans straight through the red and returns a 2-sample plan. eco-run
runs the default card (red for the first 34.8 s) with it: the vehicle must cross on green,
every fault must be replaced by the bench's plan with its cause on /planning/status, and
report.json must count the causes. About a minute of real time.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest
from eco_planner_pkg.testing import install_fault_cycle

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

DEFAULT = Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml'
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']

@pytest.mark.timeout(400)
def test_five_plugin_faults_in_the_full_graph_never_move_the_car_through_red(
        isolated_net, tmp_path):
    site = install_fault_cycle(tmp_path / 'site')
    env = {'PYTHONPATH': f'{site}{os.pathsep}{os.environ.get("PYTHONPATH", "")}'}
    run_dir = tmp_path / 'faults'
    result = isolated_net.run([*ECO_RUN, str(DEFAULT), '--run-dir', str(run_dir),
                               '--set', 'planner.plugin=faultcycle'], env=env, timeout=380)
    out = result.stdout[-3000:] + result.stderr[-2000:]
    assert result.returncode == 0, out   # PASS: crossed on green, the run evaluated
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert summary['stop_line_crossing_state'] == 'green', out
    status = json.loads((run_dir / 'report.json').read_text())['planner_status']
    causes = status['fallback_causes']
    assert status['plugins'] == ['faultcycle']
    assert causes.get('planner_exception', 0) >= 10, causes   # raise
    assert causes.get('deadline', 0) >= 5, causes             # slow
    assert causes.get('contract', 0) >= 30, causes            # nan, red, short
    assert 'planner faultcycle raised: RuntimeError: boom' in (
        run_dir / 'logs' / 'planner.log').read_text()
