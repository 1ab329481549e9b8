"""The shipped sumo-actuated card through the full graph (eco-run): SUMO inside
spat_sim_node on ROS time, its signal recorded on /spat/truth and judged by it; a SUMO
that dies mid-run ends the test as a fault, with the vehicle stopped and the bag intact."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from eco_bag.bag_check import check_mcap
from eco_bag.bag_reader import load_run
from eco_bringup.outcome import Exit
from eco_bringup.run_cli import REQUIRED_TOPICS
from eco_bringup.sim.sweep_cli import shipped_card
from eco_bringup.testing import run_tail

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']


@pytest.mark.timeout(400)
def test_the_sumo_card_passes_the_full_graph_judged_by_sumos_signal(isolated_net, tmp_path,
                                                                     sumo):
    run_dir = tmp_path / 'run'
    result = isolated_net.run([*ECO_RUN, shipped_card('sumo-actuated'), '--run-dir',
                               str(run_dir)], timeout=380)
    assert result.returncode == Exit.PASS, run_tail(run_dir, result.stdout + result.stderr)
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert summary['stop_line_crossing_state'] == 'green', summary
    bag = check_mcap(run_dir / 'run.mcap', (*REQUIRED_TOPICS, '/spat/truth'))
    assert bag.ok, bag.problems
    run = load_run(run_dir)
    states = [s for s, _t in run.signal_truth]
    assert states[:2] == ['red', 'green'], run.signal_truth[:4]
    crossing = summary['stop_line_crossing_time']
    green = run.signal_truth[1][1]
    assert crossing >= green
    assert (run_dir / 'sumo' / 'intersection.net.xml').is_file()
    assert len(run.detector_actuations) > 5   # cross traffic at the major road's detectors
    report = json.loads((run_dir / 'report.json').read_text())
    assert 'the signal as it ran' in json.dumps(report)


# stop: the simulation is gone (any libsumo error); stall: its step never returns, which
# faulthandler's watchdog ends after sumo_stall_s (libsumo holds the GIL: no Python thread
# could), naming where it hung
FAULTS = {'stop': ('code 4', ('SUMO stopped 15.', 's after the start')),
          'stall': ('code 1', ('Timeout (0:00:02)!', 'in _step'))}


@pytest.mark.timeout(400)
@pytest.mark.parametrize('fault', sorted(FAULTS))
def test_sumo_failing_mid_run_is_an_orderly_fault_with_a_readable_bag(isolated_net, tmp_path,
                                                                     sumo, fault):
    run_dir = tmp_path / 'run'
    result = isolated_net.run([*ECO_RUN, shipped_card('sumo-actuated'), '--run-dir',
                               str(run_dir), '--set', 'scenario.spat_params.sumo_fault_after_s=15',
                               '--set', f'scenario.spat_params.sumo_fault={fault}'],
                              timeout=380)
    assert result.returncode == Exit.NODE_CRASH, run_tail(run_dir, result.stdout + result.stderr)
    text = result.stdout + result.stderr
    code, lines = FAULTS[fault]
    spat_log = (run_dir / 'logs' / 'spat.log').read_text(errors='replace') \
        if (run_dir / 'logs' / 'spat.log').exists() else ''
    assert all(line in spat_log for line in lines), spat_log[-3000:]
    assert f'node crash: spat exited with {code}' in text, text[-3000:]
    bag = check_mcap(run_dir / 'run.mcap', REQUIRED_TOPICS)
    assert bag.ok, bag.problems
    run = load_run(run_dir)
    # No SPaT from the fault on: the plans stop at the line (stale SPaT forbids crossing)
    # and the vehicle slows for it. The monitor waits at most 10 s for a standstill before
    # it ends the run, so from far away the stop is still under way when the run ends.
    e = run.executed
    assert float(e.s.max()) < 160.0               # never at or past the stop line
    last = e.t >= float(e.t[-1]) - 5.0            # slowing down, to the end of the run
    assert float(e.v[-1]) < 5.0 - 1.0             # (it held its 5 m/s entry speed before)
    assert float(np.diff(e.v[last]).max()) < 0.05
    # the stop it is making lies before the line at the bench's comfortable deceleration
    assert float(e.s[-1]) + float(e.v[-1]) ** 2 / (2 * 1.0) < 160.0
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert summary['dbw_status_at_end']['timeouts'] == '0'
    assert summary['stop_line_crossing_time'] is None
