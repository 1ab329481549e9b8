"""eco-monitor's start-up verdicts (stages starting and engaging), judged on a fake graph
with a hand-driven clock: an ECU FAULT, and the start-up timeout naming what it waited for."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest
from eco_bringup.card import load_card
from eco_bringup.monitor import SETTLE_S, Judge, Observed
from eco_bringup.outcome import Exit

CARD = load_card(Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml')
READY_S = CARD.run.limits.ready_s
PLANNER = SimpleNamespace(name='planner', start_stage=0,
                          ready_check=SimpleNamespace(kind='ros_node', value='eco_planner'))


class FakeMonitor:
    """The RunMonitor surface the judge reads before the test starts."""

    def __init__(self, nodes=()):
        self.seen = Observed()
        self.nodes = set(nodes)
        self.lifecycle = None

    def graph_nodes(self):
        return self.nodes

    def subscriber_nodes(self, topic):
        return set()

    def spat_phase(self):
        return ('no SPaT', None)


def judge_at(monitor, times):
    """A Judge whose clock reads `times` in turn (the first is its start)."""
    clock = iter(times)
    return Judge(CARD, None, [PLANNER], monitor, clock=lambda: next(clock))


def test_a_missing_node_times_out_naming_it(capsys):
    judge = judge_at(FakeMonitor(), [0.0, 1.0, READY_S + 1.0])
    assert judge.step() is False and judge.outcome is None
    judge.step()
    assert judge.outcome.code == Exit.TIMEOUT
    assert judge.outcome.cause == f'start-up timeout after {READY_S:.0f} s: waiting for planner'


@pytest.mark.parametrize('stage_nodes', [(), ('eco_planner',)], ids=['starting', 'engaging'])
def test_an_ecu_fault_before_the_test_is_an_ecu_fault_in_either_stage(stage_nodes, capsys):
    monitor = FakeMonitor(stage_nodes)
    judge = judge_at(monitor, [0.0, 1.0, 2.0, 2.0 + 2 * SETTLE_S])
    judge.step()
    assert judge.stage == ('engaging' if stage_nodes else 'starting')
    monitor.seen.dbw = {'state': 'FAULT', 'reason': 'COUNTER_CONFLICT'}
    judge.step()  # seen: it settles (other statuses may still arrive) before it is final
    assert judge.outcome is None
    judge.step()
    assert judge.outcome.code == Exit.ECU_FAULT
    assert judge.outcome.cause == ('ECU FAULT during start-up: state FAULT, reason '
                                   'COUNTER_CONFLICT')


@pytest.mark.parametrize('dbw, waiting_for', [
    ({}, 'ecu (no ECU state on /dbw/status yet)'),
    ({'state': 'READY'}, 'ECU state READY, never ACTIVE (the tracker enables it)'),
])
def test_an_ecu_never_active_times_out_naming_its_state(dbw, waiting_for, capsys):
    monitor = FakeMonitor(['eco_planner'])
    judge = judge_at(monitor, [0.0, 1.0, READY_S + 1.0])
    judge.step()
    assert judge.stage == 'engaging'
    monitor.seen.dbw = dbw
    judge.step()
    assert judge.outcome.code == Exit.TIMEOUT
    assert judge.outcome.cause == f'start-up timeout after {READY_S:.0f} s: waiting for {waiting_for}'


def caught_signals(pid: int) -> int:
    """The process's mask of signals it has handlers for (/proc/PID/status SigCgt)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('SigCgt:'):
            return int(line.split()[1], 16)
    return 0


@pytest.mark.multiprocess
def test_a_crash_reported_during_start_up_is_a_verdict_not_a_kill(isolated_net, tmp_path):
    """The runner's SIGUSR1 as soon as the monitor handles SIGTERM (its guard, installed
    before rclpy starts): the monitor judges NODE_CRASH and writes monitor.json. On the tree
    before, SIGUSR1 was caught only after rclpy.init and the node's creation, and a crash
    reported in that window killed the monitor (exit -10, no verdict)."""
    import json
    import signal
    import subprocess
    import time

    from eco_bringup.card import dump_card
    from eco_bringup.nodeset import MONITOR, node_set
    run_dir = tmp_path / 'run'
    run_dir.mkdir()
    dump_card(CARD, run_dir / 'card.yaml')
    spec = next(s for s in node_set(CARD, run_dir, write=False) if s.name == MONITOR)
    proc = isolated_net.popen(list(spec.argv), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while not caught_signals(proc.pid) & (1 << (signal.SIGTERM - 1)):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stdout.read()
        time.sleep(0.001)
    proc.send_signal(signal.SIGUSR1)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == Exit.NODE_CRASH, out.decode(errors='replace')[-2000:]
    verdict = json.loads((run_dir / 'monitor.json').read_text())
    assert verdict['outcome'] == 'NODE_CRASH', verdict
    assert b'"event": "end"' in out
