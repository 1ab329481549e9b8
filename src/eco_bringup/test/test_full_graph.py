"""Acceptance through the full graph, in the isolated namespace: one run per eco planner.

Each run starts the six processes with eco-run on the default card (reference scenario 1)
and takes about a minute of real time. The campaigns take 5-7 minutes each and only run
with ECO_RUN_CAMPAIGNS=1:
    ECO_RUN_CAMPAIGNS=1 tools/netns-run python -m pytest src/eco_bringup -k campaign_full
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest
from eco_bag.bag_check import check_mcap
from eco_bringup.campaign_report import metrics
from eco_bringup.run_cli import REQUIRED_TOPICS

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

DEFAULT = Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml'
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']
ECO_CAMPAIGN = [sys.executable, '-m', 'eco_bringup.campaign']


def _tail(run_dir: Path, result) -> str:
    logs = []
    for log in sorted((run_dir / 'logs').glob('*.log')) if (run_dir / 'logs').is_dir() else []:
        lines = log.read_text(errors='replace').splitlines()[-8:]
        logs.append(f'--- {log.name}\n' + '\n'.join(lines))
    return (result.stdout[-3000:] + '\n' + result.stderr[-2000:] + '\n' + '\n'.join(logs))


# The tracker's position-tracking target on the reference scenario (eco_control_pkg's
# closed-loop tests hold it to rmse_s <= 0.3 m).
TRACKER_RMSE_BOUND_M = 0.3


@pytest.mark.timeout(400)
@pytest.mark.parametrize('planner', ['optimization', 'analytical'])
def test_reference_run_through_the_full_graph(isolated_net, tmp_path, planner):
    run_dir = tmp_path / f'run-{planner}'
    result = isolated_net.run([*ECO_RUN, str(DEFAULT), '--set', f'planner.plugin={planner}',
                               '--run-dir', str(run_dir)], timeout=380)
    assert result.returncode == 0, _tail(run_dir, result)
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    # Crossed the stop line, on green (the monitor checks every odometry sample).
    assert summary['stop_line_crossing_state'] == 'green', summary
    assert summary['t0'] is not None
    # No ECU fault, no command timeout.
    dbw = summary['dbw_status_at_end']
    assert dbw.get('state') == 'ACTIVE', dbw
    assert dbw.get('timeouts') == '0', dbw
    # A valid, finalised MCAP with the whole graph in it, and the CAN trace.
    bag = check_mcap(run_dir / 'run.mcap', REQUIRED_TOPICS)
    assert bag.ok, bag.problems
    assert (run_dir / 'can.log').stat().st_size > 1000
    assert (run_dir / 'card.yaml').is_file()
    # The report: U(J), U(J^B), U(J*), RMSE and G; RMSE within the tracker's bound.
    report = json.loads((run_dir / 'report.json').read_text())
    values = metrics(report)
    missing = [k for k in ('U(J)', 'U(J^B)', 'U(J*)', 'RMSE', 'G') if values[k] is None]
    assert not missing, (missing, report)
    assert values['RMSE'] <= TRACKER_RMSE_BOUND_M, values
    assert (run_dir / 'report.md').is_file()
    for name in ('recorder', 'ecu', 'bridge', 'spat', 'planner', 'tracker'):
        assert (run_dir / 'logs' / f'{name}.log').is_file()
    # The soak analysis works on any run directory: every command is matched to its state.
    from eco_bringup.soak import analyse
    fig = analyse(run_dir)
    assert fig.commands > 1000, fig
    assert 0 < fig.transport_p50_ms <= fig.state_age_p50_ms < 20, fig
    assert fig.ecu_timeouts == 0 and fig.planner_cycles > 300, fig


@pytest.mark.timeout(200)
@pytest.mark.parametrize('after_s', [3.0, 15.0])
def test_ctrl_c_stops_in_order_and_leaves_a_valid_bag(isolated_net, tmp_path, after_s):
    """Ctrl-C during start-up and during the test: exit 130, recorder last, bag finalised."""
    import signal
    import subprocess
    import time
    run_dir = tmp_path / 'interrupted'
    proc = isolated_net.popen([*ECO_RUN, str(DEFAULT), '--run-dir', str(run_dir)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(after_s)
    code = isolated_net.stop(proc, signal.SIGINT, timeout=120)
    out = proc.stdout.read()
    assert code == 130, out[-3000:]
    stops = [line.split()[1] for line in out.splitlines() if line.startswith('stopping ')]
    assert stops[-1] == 'recorder' and len(stops) >= 5, out[-3000:]
    bag = check_mcap(run_dir / 'run.mcap')
    assert bag.ok and bag.messages > 0, bag.problems
    assert json.loads((run_dir / 'eco-run.json').read_text())['outcome'] == 'INTERRUPTED'


campaigns = pytest.mark.skipif(os.environ.get('ECO_RUN_CAMPAIGNS') != '1',
                               reason='the paper campaigns take 5-7 min each; '
                                      'set ECO_RUN_CAMPAIGNS=1 to run them')


@campaigns
@pytest.mark.timeout(3600)
@pytest.mark.parametrize('name, indicator, count', [('paper-resilience', 'G', 8),
                                                    ('paper-robustness', 'R', 6)])
def test_campaign_full(isolated_net, tmp_path, name, indicator, count):
    result = isolated_net.run([*ECO_CAMPAIGN, name, '--output-dir', str(tmp_path)],
                              timeout=3500)
    camp = tmp_path / 'campaigns' / name
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    rows = json.loads((camp / 'summary.json').read_text())['rows']
    assert len(rows) == count
    assert all(r['status'] == 'done' and r[indicator] is not None for r in rows), rows
