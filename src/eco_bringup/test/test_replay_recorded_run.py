"""eco-replay and eco-replan on a real full-graph recording (the replay and re-planning acceptance).

One short optimization run is recorded once per module with eco-run (all six processes,
real DDS and CAN-over-UDP in an isolated namespace, ~30 s) and reused by every test:
- eco-replay at --rate 2 while a second recorder records: same count and same bytes per
  replayed topic;
- eco-replan --planner optimization reproduces the recorded arrival times (within 0.1 s
  for >= 95 % of the cycles); --planner analytical writes the comparison table;
- at --rate 4 (eco-replan always publishes /clock) the new plans are stamped in recorded
  time and the comparison holds.
Run: tools/netns-run python -m pytest src/eco_bringup/test/test_replay_recorded_run.py
(ECO_REPLAY_SOURCE_RUN=<run dir> runs the same tests on an existing eco-run recording.)
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from eco_bag.bag_reader import load_run, read_raw
from eco_eval.replan import MATCH_SHARE
from eco_eval.replan_cli import replay_window
from eco_isolation import IsolatedNetwork, IsolationUnavailable

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

CARD = Path(__file__).resolve().parents[2] / 'eco_bringup' / 'config' / 'cards' / 'default.yaml'
# A 60 m approach with a 15 s red: the optimization planner has to slow down for the green.
# The recording gives its solver the same room as the re-plans below (the fidelity check
# needs recorded plans the wall-clock deadline did not shape; in a fresh clone's first runs
# one live solve missed the 25 ms deadline and fell back).
SHORT = ('scenario.stop_line=60', 'scenario.signal.red_s=15', 'scenario.signal.green_s=30',
         'scenario.exit_distance=10', 'planner.plugin_params.deadline_ms=500.0')
REPLAN = [sys.executable, '-m', 'eco_eval.replan_cli']
# The optimization plugin falls back when a solve misses its 25 ms wall-clock deadline, and
# on this shared 2-core machine a re-plan beside other jobs does (p99 up to 90 ms) where the
# recorded run did not (p99 9 ms). The fidelity tests are about the replayed inputs, so they
# give the solver room; the deadline never bound the recorded plans.
ROOMY = ('--set', 'optimization.deadline_ms=500')


@pytest.fixture(scope='module')
def recorded_run(tmp_path_factory) -> Path:
    """The recording; ECO_REPLAY_SOURCE_RUN=<run dir> uses an existing eco-run run instead."""
    given = os.environ.get('ECO_REPLAY_SOURCE_RUN')
    if given:
        return Path(given)
    try:
        net = IsolatedNetwork()
    except IsolationUnavailable as err:
        pytest.fail(str(err), pytrace=False)
    run_dir = tmp_path_factory.mktemp('recorded') / 'optimization'
    try:
        sets = [arg for item in SHORT for arg in ('--set', item)]
        result = net.run([sys.executable, '-m', 'eco_bringup.run_cli', str(CARD), *sets,
                          '--no-eval', '--run-dir', str(run_dir)], timeout=300)
    finally:
        net.close()
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    return run_dir


def _messages(path: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    for message in read_raw(path)[0]:
        out.setdefault(message.topic, []).append(message.data)
    return out


def _is_subsequence(part: list[bytes], whole: list[bytes]) -> bool:
    it = iter(whole)
    return all(any(x == y for y in it) for x in part)


@pytest.mark.timeout(240)
def test_replay_of_a_real_recording_is_recorded_back_identically(recorded_run, isolated_net,
                                                                  tmp_path):
    out = tmp_path / 'again'
    recorder = isolated_net.popen(
        isolated_net.python('-m', 'eval_recorder.recorder_node', '--ros-args',
                            '-p', f'output_dir:={out}'),
        stdout=open(tmp_path / 'rec.log', 'w'), stderr=subprocess.STDOUT)
    while not (out / 'metadata.yaml').exists():
        assert recorder.poll() is None, (tmp_path / 'rec.log').read_text()
        time.sleep(0.05)
    started = time.monotonic()
    result = isolated_net.run(isolated_net.python(
        '-m', 'eval_recorder.replay', str(recorded_run), '--rate', '2', '--clock',
        '--wait-for-subscribers'), timeout=150)  # the recorder, on every replayed topic
    elapsed = time.monotonic() - started
    assert result.returncode == 0, result.stderr[-3000:]
    assert '100 %' in result.stderr  # the progress line reached the end
    time.sleep(1.0)
    assert isolated_net.stop(recorder, signal.SIGINT, timeout=30) == 0
    original = _messages(recorded_run / 'run.mcap')
    again = _messages(out / 'run.mcap')
    replayed = sorted(t for t in original if original[t])
    assert {'/spat', '/vehicle/odom', '/vehicle/accel', '/planning/trajectory'} <= set(replayed)
    for topic in replayed:
        if topic in ('/rosout', '/parameter_events'):
            # the live graph logs and announces its parameters too (the replay node, the
            # recorder), whenever discovery lets the recorder hear them: ours are all in it
            assert _is_subsequence(original[topic], again[topic]), topic
            continue
        assert len(again.get(topic, [])) == len(original[topic]), topic
        assert again[topic] == original[topic], f'{topic}: bytes differ'
    assert again.get('/clock'), '/clock was not published'
    duration = load_run(recorded_run).executed
    span = float(duration.t[-1] - duration.t[0])
    assert elapsed >= span / 2 * 0.9  # the recording at rate 2


def _replan(isolated_net, recorded_run: Path, out: Path, *args: str, timeout=240):
    result = isolated_net.run([*REPLAN, str(recorded_run), '--run-dir', str(out), *args],
                              timeout=timeout)
    logs = '\n'.join(f'--- {p.name}\n' + p.read_text(errors='replace')[-1500:]
                     for p in sorted((out / 'logs').glob('*.log'))) if out.exists() else ''
    return result, result.stdout + '\n' + result.stderr[-3000:] + '\n' + logs


@pytest.mark.timeout(300)
def test_replan_with_the_recorded_planner_reproduces_its_arrival_times(recorded_run,
                                                                     isolated_net, tmp_path):
    out = tmp_path / 'replan-opt'
    result, why = _replan(isolated_net, recorded_run, out, '--planner', 'optimization', *ROOMY)
    assert result.returncode == 0, why
    info = json.loads((out / 'replan.json').read_text())
    assert info['source'] == str(recorded_run.resolve())
    s = info['summary']
    assert s['arrival_compared'] >= 0.8 * s['recorded_plans'], s
    assert s['arrival_within_tolerance_share'] >= MATCH_SHARE, s
    assert s['new_plans_on_red'] == 0, s
    # a cycle in which the live planner fell back (a solve over its wall-clock deadline, or
    # failed, on a loaded host) compares two planners: it is left out of the share above
    assert s['arrival_skipped_fallback'] <= s['fallbacks_new'] + s['fallbacks_recorded'], s
    # the new plans were recorded beside the original ones
    new = _messages(out / 'run.mcap')
    original = _messages(recorded_run / 'run.mcap')
    assert new['/recorded/planning/trajectory'] == original['/planning/trajectory']
    # every new plan made while the replay ran was compared; the planner may record one
    # more after the inputs stopped (its timer on the last /clock), which is not
    lo, hi = replay_window(load_run(recorded_run))
    stamps = [p.stamp for p in load_run(out).plans]
    assert sum(lo <= t <= hi for t in stamps) == s['new_plans'], (len(stamps), lo, hi)


@pytest.mark.timeout(300)
def test_replan_with_another_plugin_writes_the_comparison_table(recorded_run, isolated_net,
                                                                 tmp_path):
    out = tmp_path / 'replan-analytical'
    result, why = _replan(isolated_net, recorded_run, out, '--planner', 'analytical',
                          '--rate', '2')
    assert result.returncode == 0, why
    table = (out / 'replan.md').read_text()
    assert 'Δ arrival (s)' in table and 'solve new (ms)' in table
    rows = [line for line in table.splitlines() if line.startswith('| ') and
            not line.startswith('| t (s)')]
    s = json.loads((out / 'replan.json').read_text())['summary']
    assert len(rows) == s['new_plans'] >= 100
    assert s['solve_ms_new_p50'] is not None and s['solve_ms_new_p99'] >= s['solve_ms_new_p50']
    assert 'crossing on red by the recorded SPaT' in result.stdout
    assert len((out / 'replan.csv').read_text().splitlines()) == len(rows) + 1


@pytest.mark.timeout(300)
def test_replan_at_rate_4_plans_in_recorded_time(recorded_run, isolated_net, tmp_path):
    out = tmp_path / 'replan-fast'
    started_wall = time.time()
    t0 = time.monotonic()
    result, why = _replan(isolated_net, recorded_run, out, '--rate', '4', *ROOMY)
    elapsed = time.monotonic() - t0
    assert result.returncode == 0, why
    source = load_run(recorded_run)
    new = load_run(out)
    first, last = float(source.executed.t[0]), float(source.executed.t[-1])
    stamps = [p.stamp for p in new.plans]
    # recorded time: inside the recording's span, long before this test started
    assert all(first - 1.0 <= t <= last + 1.0 for t in stamps), (min(stamps), max(stamps))
    assert last < started_wall - 1.0
    assert elapsed < last - first, "rate 4 did not run faster than real time"
    s = json.loads((out / 'replan.json').read_text())['summary']
    assert s['matched_cycles'] >= 0.9 * s['new_plans'], s
    assert s['arrival_within_tolerance_share'] >= MATCH_SHARE, s
