"""tools/eco_full_graph.py, the run loop of bench-planner-node and bench-control-gaps: it
reads a run's bag through the bench's reader and counts fallbacks with the one parser."""
from __future__ import annotations

from collections import Counter

import eco_full_graph
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eco_bag.mcap_bag import BagOptions, BagWriter, TopicInfo
from eco_planner_pkg.status import PlannerReport, report_to_msg
from rclpy.serialization import serialize_message


def _report(solve_ms: float, status: str, fallback: bool) -> PlannerReport:
    return PlannerReport('optimization', solve_ms, status, fallback, None, None, '', 1, None)


def test_replan_times_and_fallback_causes_come_from_a_real_bag(tmp_path):
    run = tmp_path / 'run'
    bag = BagWriter(run, BagOptions())
    bag.add_topic(TopicInfo('/planning/status', 'diagnostic_msgs/msg/DiagnosticArray'))
    bag.add_topic(TopicInfo('/control/status', 'diagnostic_msgs/msg/DiagnosticArray'))
    reports = [_report(1.25, 'ok', False), _report(35.0, 'fallback:deadline(35ms)', True),
               _report(0.9, 'fallback:solver_failed(2);spat_stale', True),
               _report(1.5, 'fallback:contract:crosses_on_red;fallback_broke:x', True)]
    for i, report in enumerate(reports):
        t_ns = (i + 1) * 100_000_000
        bag.write('/planning/status', serialize_message(report_to_msg(report, t_ns * 1e-9)),
                  t_ns, t_ns)
    for gap in ('12.5', '23.8'):   # the last /control/status is the tracker's total
        msg = DiagnosticArray(status=[DiagnosticStatus(
            name='tracker', values=[KeyValue(key='max_command_gap_ms', value=gap)])])
        bag.write('/control/status', serialize_message(msg), 500_000_000, 500_000_000)
    bag.close()
    solve, causes = eco_full_graph.planner_status(run)
    assert solve == [1.25, 35.0, 0.9, 1.5]
    assert causes == Counter({'deadline': 1, 'solver_failed': 1, 'contract': 1})
    bag_file = next(run.glob('*.mcap'))
    assert eco_full_graph.last_control_status(bag_file) == {'max_command_gap_ms': '23.8'}


def test_a_tree_that_is_not_built_is_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        eco_full_graph.main(['planner-node', '2', str(tmp_path)])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith(f'{tmp_path}: not a built checkout (tools/eco_env.sh and '
                            'install/ expected)')
    with pytest.raises(SystemExit):
        eco_full_graph.main(['control-gaps', '0'])
    assert 'at least one run' in capsys.readouterr().err


def _fake_tree(tmp_path, netns_run: str):
    """A built-looking checkout whose tools/netns-run is `netns_run` (a real process)."""
    tree = tmp_path / 'tree'
    (tree / 'tools').mkdir(parents=True)
    (tree / 'install').mkdir()
    (tree / 'tools' / 'eco_env.sh').write_text('# nothing to set up\n')
    script = tree / 'tools' / 'netns-run'
    script.write_text('#!/usr/bin/env bash\n' + netns_run)
    script.chmod(0o755)
    return tree


def test_a_run_that_hangs_is_stopped_like_ctrl_c_and_reported(tmp_path, monkeypatch, capsys):
    mark = tmp_path / 'mark'
    tree = _fake_tree(tmp_path, 'trap \'echo "SIGTERM $*" >> "$ECO_TEST_MARK"; exit 143\' TERM\n'
                                'echo "run directory: $ECO_TEST_MARK.run"\n'
                                'echo "eco-run: still running"; echo last\n'
                                'sleep 60 & wait\n')
    monkeypatch.setenv('ECO_TEST_MARK', str(mark))
    monkeypatch.setattr(eco_full_graph, 'RUN_TIMEOUT_S', 1)
    assert eco_full_graph.main(['planner-node', '1', str(tree), '--set', 'x=1']) == 0
    # the run got eco-run's Ctrl-C signal with the card and the options, and its line says so
    card = eco_full_graph.CARD
    assert mark.read_text() == f'SIGTERM eco-run {card} --set x=1\n'
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].startswith('run 1: run timed out after 1 s | no bag (log: ')


def test_a_run_that_ended_before_its_nodes_started_is_a_line(tmp_path, monkeypatch, capsys):
    """A run whose bag exists but whose tracker and ECU sim never wrote a log (a node crashed
    at start-up, 2026-12-25: the loop died on a FileNotFoundError traceback)."""
    run_dir = tmp_path / 'early'
    bag = BagWriter(run_dir, BagOptions())
    bag.add_topic(TopicInfo('/control/status', 'diagnostic_msgs/msg/DiagnosticArray'))
    bag.close()
    next(run_dir.glob('*.mcap')).rename(run_dir / 'run.mcap')
    (run_dir / 'logs').mkdir()
    tree = _fake_tree(tmp_path, f'echo "run directory: {run_dir}"\n'
                                'echo "eco-run: FAIL (NODE_CRASH): node crash: tracker"\n')
    assert eco_full_graph.main(['control-gaps', '1', str(tree)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out == ['run 1: FAIL | deadline misses 0 | max command gap ? ms | longest status '
                   'publish ? ms | ECU timeouts ? | planner fallbacks 0']
