"""The supervisor with real child processes: order, escalation, groups, crash detection."""
from __future__ import annotations

import sys
import textwrap
import time
from pathlib import Path

import pytest
from eco_bringup.nodeset import ProcessSpec, ReadyCheck
from eco_bringup.supervisor import Supervisor

pytestmark = pytest.mark.slow

# A child that records the signal it got and when, then exits (or ignores it).
CHILD = textwrap.dedent('''
    import os, signal, sys, time
    name, journal, ignore = sys.argv[1], sys.argv[2], sys.argv[3].split(',')
    def on(sig, frame):
        with open(journal, 'a') as fh:
            fh.write(f'{time.monotonic():.6f} {name} {signal.Signals(sig).name}\\n')
        if signal.Signals(sig).name not in ignore:
            sys.exit(0)
    signal.signal(signal.SIGINT, on)
    signal.signal(signal.SIGTERM, on)
    print(f'{name} up', flush=True)
    if len(sys.argv) > 4:
        time.sleep(float(sys.argv[4]))
        print(f'{name} fails now', flush=True)
        sys.exit(3)
    while True:
        time.sleep(0.05)
''')


def _spec(tmp: Path, name: str, order: int, ignore: str = '', crash_after: str = ''):
    script = tmp / 'child.py'
    script.write_text(CHILD)
    argv = [sys.executable, str(script), name, str(tmp / 'journal'), ignore]
    if crash_after:
        argv.append(crash_after)
    return ProcessSpec(name, 'test', 'child', tuple(argv), {'PYTHONUNBUFFERED': '1'},
                       ReadyCheck('ros_node', '/x'), order)


def _wait_logs(sup, names, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(f'{n} up' in (sup.log_dir / f'{n}.log').read_text() for n in names
               if (sup.log_dir / f'{n}.log').exists()) and all(
                (sup.log_dir / f'{n}.log').exists() for n in names):
            return
        time.sleep(0.05)
    raise AssertionError('children did not come up')


def _journal(tmp: Path) -> list[tuple[str, str]]:
    lines = (tmp / 'journal').read_text().split('\n')
    return [tuple(line.split()[1:]) for line in lines if line]


def test_stops_in_order_recorder_last_with_sigint(tmp_path):
    sup = Supervisor(tmp_path / 'logs')
    names = [('recorder', 90), ('ecu', 40), ('planner', 10), ('tracker', 0)]
    for name, order in names:
        sup.start(_spec(tmp_path, name, order))
    _wait_logs(sup, [n for n, _ in names])
    assert sup.crashed() is None
    order = []
    codes = sup.stop_all(5.0, on_stop=order.append)
    assert order == ['tracker', 'planner', 'ecu', 'recorder']
    assert [n for n, _ in _journal(tmp_path)] == order
    assert all(sig == 'SIGINT' for _, sig in _journal(tmp_path))
    assert codes == {n: 0 for n in order}
    assert sup.alive() == []


def test_escalates_to_sigterm_then_sigkill(tmp_path):
    sup = Supervisor(tmp_path / 'logs')
    stubborn = sup.start(_spec(tmp_path, 'stubborn', 0, ignore='SIGINT'))
    deaf = sup.start(_spec(tmp_path, 'deaf', 1, ignore='SIGINT,SIGTERM'))
    _wait_logs(sup, ['stubborn', 'deaf'])
    t = time.monotonic()
    codes = sup.stop_all(0.5)
    assert time.monotonic() - t < 15
    assert codes['stubborn'] == 0 and stubborn.stop_signal == 'SIGTERM'
    assert codes['deaf'] == -9 and deaf.stop_signal == 'SIGKILL'
    assert ('stubborn', 'SIGINT') in _journal(tmp_path)
    assert ('deaf', 'SIGTERM') in _journal(tmp_path)


def test_crash_is_detected_and_named_with_its_log(tmp_path):
    sup = Supervisor(tmp_path / 'logs')
    sup.start(_spec(tmp_path, 'steady', 0))
    sup.start(_spec(tmp_path, 'planner', 1, crash_after='0.5'))
    deadline = time.monotonic() + 10
    crash = None
    while crash is None and time.monotonic() < deadline:
        crash = sup.crashed()
        time.sleep(0.05)
    assert crash is not None
    assert crash.name == 'planner' and crash.returncode == 3
    text = crash.describe()
    assert 'planner exited with code 3' in text and 'planner fails now' in text
    sup.stop_all(2.0)
    assert sup.crashed() is None  # stopped children are not crashes


def test_a_child_whose_end_is_the_runs_own_is_no_crash(tmp_path):
    """eco-run's monitor ends with its verdict (9 = TRACKER_EMERGENCY after a planner loss):
    read between eco-run's check of the monitor and its crash check, that end was named
    "node crash: monitor" (test_parts, 2026-12-25). Named as `besides`, it is never a crash;
    another child's end still is."""
    sup = Supervisor(tmp_path / 'logs')
    sup.start(_spec(tmp_path, 'steady', 0))
    sup.start(_spec(tmp_path, 'monitor', 1, crash_after='0.3'))
    deadline = time.monotonic() + 10
    while sup.crashed() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert sup.crashed().name == 'monitor'      # what the race gave
    assert sup.crashed(besides='monitor') is None
    sup.start(_spec(tmp_path, 'planner', 2, crash_after='0.3'))
    deadline = time.monotonic() + 10
    while sup.crashed(besides='monitor') is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert sup.crashed(besides='monitor').name == 'planner'
    sup.stop_all(2.0)


def test_whole_process_group_is_stopped(tmp_path):
    # A child that starts a grandchild which ignores SIGINT: killpg reaches it too.
    script = tmp_path / 'parent.py'
    pidfile = tmp_path / 'grandchild.pid'
    script.write_text(textwrap.dedent(f'''
        import subprocess, sys, time, signal
        g = subprocess.Popen([sys.executable, '-c',
            'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)'])
        open({str(pidfile)!r}, 'w').write(str(g.pid))
        print('parent up', flush=True)
        time.sleep(60)
    '''))
    sup = Supervisor(tmp_path / 'logs')
    sup.start(ProcessSpec('parent', 't', 'p', (sys.executable, str(script)), {},
                          ReadyCheck('ros_node', '/p'), 0))
    _wait_logs(sup, ['parent'])
    deadline = time.monotonic() + 5
    while not pidfile.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    grandchild = int(pidfile.read_text())
    sup.stop_all(1.0)
    time.sleep(0.2)
    assert not _running(grandchild)


def _running(pid: int) -> bool:
    """Alive and not a zombie (an orphan's zombie waits for a reaper we do not control)."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat[stat.rfind(')') + 2] != 'Z'


def test_missing_executable_is_a_clear_error(tmp_path):
    sup = Supervisor(tmp_path / 'logs')
    with pytest.raises(RuntimeError, match='cannot start ghost .*eco_env.sh'):
        sup.start(ProcessSpec('ghost', 't', 'g', ('/nonexistent/ghost_node',), {},
                              ReadyCheck('ros_node', '/g'), 0))


def test_cpu_is_sampled_per_child(tmp_path):
    busy = tmp_path / 'busy.py'
    busy.write_text('import time\nprint("busy up", flush=True)\nt=time.time()\n'
                    'while time.time() - t < 30: pass\n')
    idle = tmp_path / 'idle.py'
    idle.write_text('import time\ntime.sleep(30)\n')
    sup = Supervisor(tmp_path / 'logs')
    for name, script in (('busy', busy), ('idle', idle)):
        sup.start(ProcessSpec(name, 't', name, (sys.executable, str(script)), {},
                              ReadyCheck('ros_node', '/b'), 0))
    time.sleep(1.5)
    cpu = sup.sample_cpu()
    sup.stop_all(1.0)
    # On a loaded machine the busy child gets less than a core, but far more than idle.
    assert cpu['busy'] > cpu['idle'] + 0.1, cpu


# A child that takes its scheduling as every bench process does (eco_common.realtime),
# after a start-up phase that must still run at normal scheduling.
SCHEDULED_SLEEPER = textwrap.dedent("""
    import os, sys, time
    before = os.sched_getscheduler(0)
    from eco_common.realtime import apply_own_scheduling
    print('start-up policy', before, 'then:', apply_own_scheduling(), flush=True)
    print(sys.argv[1], 'up', flush=True)
    time.sleep(30)
""")


def _policy_nice(pid: int) -> tuple[int, int]:
    import os
    stat = Path(f'/proc/{pid}/stat').read_text()
    return os.sched_getscheduler(pid), int(stat[stat.rfind(')') + 2:].split()[16])


def test_niceness_is_taken_by_the_child(tmp_path):
    sleeper = tmp_path / 'sleeper.py'
    sleeper.write_text(SCHEDULED_SLEEPER)
    sup = Supervisor(tmp_path / 'logs')
    child = sup.start(ProcessSpec('sleeper', 't', 's', (sys.executable, str(sleeper), 'sleeper'),
                                  {}, ReadyCheck('ros_node', '/s'), 0, nice=7))
    _wait_logs(sup, ['sleeper'])
    _policy, nice = _policy_nice(child.proc.pid)
    sup.stop_all(1.0)
    assert nice == 7
    assert 'then: nice 7' in (tmp_path / 'logs' / 'sleeper.log').read_text()


def test_real_time_priority_after_the_start_up_or_a_named_fallback(tmp_path):
    import os
    sleeper = tmp_path / 'sleeper.py'
    sleeper.write_text(SCHEDULED_SLEEPER)
    sup = Supervisor(tmp_path / 'logs')
    child = sup.start(ProcessSpec('rt', 't', 's', (sys.executable, str(sleeper), 'rt'), {},
                                  ReadyCheck('ros_node', '/s'), 0, rt_priority=5, nice=3))
    _wait_logs(sup, ['rt'])
    policy, _nice = _policy_nice(child.proc.pid)
    log = (tmp_path / 'logs' / 'rt.log').read_text()
    sup.stop_all(1.0)
    # the interpreter's start-up ran at normal scheduling: nothing was applied from outside
    assert f'start-up policy {os.SCHED_OTHER} ' in log, log
    if 'then: SCHED_RR priority 5' in log:
        assert policy == os.SCHED_RR
    else:  # unprivileged: the fallback is taken and named
        assert 'not permitted' in log and 'nice 3' in log


def test_a_child_that_takes_no_scheduling_keeps_the_normal_one(tmp_path):
    """The supervisor asks; only the process decides (a third-party node is not raised)."""
    import os
    sleeper = tmp_path / 'sleeper.py'
    sleeper.write_text('import time\nprint("plain up", flush=True)\ntime.sleep(30)\n')
    sup = Supervisor(tmp_path / 'logs')
    child = sup.start(ProcessSpec('plain', 't', 's', (sys.executable, str(sleeper)), {},
                                  ReadyCheck('ros_node', '/s'), 0, rt_priority=5))
    _wait_logs(sup, ['plain'])
    policy, _nice = _policy_nice(child.proc.pid)
    sup.stop_all(1.0)
    assert policy == os.SCHED_OTHER
