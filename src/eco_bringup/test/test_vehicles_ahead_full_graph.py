"""Vehicles ahead through the full graph (eco-run, issue 23): the lead on /perception/lead
from spat_sim_node (SUMO's vehicle ahead, or a script), recorded, judged by the monitor
beside the red light, and drawn in the time-space plot; a plugin written for API 1 kept
off a hard-braking lead by the tracker's gap layer alone."""
from __future__ import annotations

import json
import os
import sys

import pytest
from eco_bag.bag_check import check_mcap
from eco_bag.bag_reader import load_run
from eco_bringup.outcome import Exit
from eco_bringup.run_cli import REQUIRED_TOPICS
from eco_bringup.sim.sweep_cli import shipped_card
from eco_bringup.testing import run_tail
from eco_planner_pkg.testing import install_lead_blind

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']


def _lead_checks(run_dir):
    bag = check_mcap(run_dir / 'run.mcap', (*REQUIRED_TOPICS, '/perception/lead'))
    assert bag.ok, bag.problems
    run = load_run(run_dir)
    leads = [lead for _t, lead in run.lead if lead is not None]
    assert len(leads) > 50 and run.lead_rejected == 0
    monitor = json.loads((run_dir / 'monitor.json').read_text())
    report = json.loads((run_dir / 'report.json').read_text())
    for verdict in (monitor['lead'], report['lead']):
        assert verdict['collisions'] == 0 and verdict['min_gap_m'] > 0, verdict
        assert verdict['floor_violations'] == 0, verdict
    assert (run_dir / 'time_space.png').stat().st_size > 10_000
    return run, monitor, report


@pytest.mark.timeout(400)
def test_the_sumo_queue_card_passes_with_the_lead_in_the_bag_and_the_plot(isolated_net,
                                                                          tmp_path, sumo):
    run_dir = tmp_path / 'run'
    result = isolated_net.run([*ECO_RUN, shipped_card('sumo-queue'), '--run-dir',
                               str(run_dir)], timeout=380)
    assert result.returncode == Exit.PASS, run_tail(run_dir, result.stdout + result.stderr)
    run, monitor, report = _lead_checks(run_dir)
    # the queue ahead held the ego: it crossed after the lead, behind its discharge
    crossing = json.loads((run_dir / 'eco-run.json').read_text())['stop_line_crossing_time']
    lead_past = min(t for t, lead in run.lead if lead is not None and lead.s[0] > 160.0)
    assert crossing > lead_past


@pytest.mark.timeout(400)
def test_an_api_1_plugin_is_kept_off_a_hard_braking_lead_by_the_tracker(isolated_net,
                                                                        tmp_path):
    site = install_lead_blind(tmp_path / 'site')
    env = {'PYTHONPATH': f'{site}{os.pathsep}{os.environ.get("PYTHONPATH", "")}'}
    run_dir = tmp_path / 'run'
    result = isolated_net.run([*ECO_RUN, shipped_card('lead-hard-braking'), '--run-dir',
                               str(run_dir), '--set', 'planner.plugin=leadblind'], env=env,
                              timeout=380)
    assert result.returncode == Exit.PASS, run_tail(run_dir, result.stdout + result.stderr)
    _run, monitor, _report = _lead_checks(run_dir)
    assert monitor['envelope']['gap_steps'] + monitor['envelope']['gap_brake_steps'] > 0
