"""eco_common.process_stop on real child processes: each step, and the group sweep."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from eco_common.process_stop import escalation, stop_group


def _child(code: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, '-c', code], start_new_session=True,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'ready'
    return proc


IGNORES = '''
import signal, sys, time
# SIGINT's Python handler is installed only when SIGINT was not ignored at the start, and
# an ignored disposition is inherited from the parent (a pytest that ran a bench main()):
# the child sets its own rule, so the test is about stop_group and not about its parent
signal.signal(signal.SIGINT, signal.default_int_handler)
for name in {names}:
    signal.signal(getattr(signal, name), signal.SIG_IGN)
print('ready', flush=True)
time.sleep(60)
'''


def test_an_orderly_child_ends_on_the_first_signal():
    proc = _child(IGNORES.format(names='()'))
    sent = []
    # failed once in a whole suite beside a busy host (2026-12-24, the exit code unknown):
    # the first wait is long, so only a child that ignores SIGINT reaches SIGTERM
    assert stop_group(proc, escalation(30.0, 5.0), sent.append) == -signal.SIGINT
    assert sent == [signal.SIGINT]


def test_each_ignored_signal_escalates_to_the_next():
    proc = _child(IGNORES.format(names="('SIGINT',)"))
    sent = []
    assert stop_group(proc, escalation(0.3, 5.0), sent.append) == -signal.SIGTERM
    assert sent == [signal.SIGINT, signal.SIGTERM]
    proc = _child(IGNORES.format(names="('SIGINT', 'SIGTERM')"))
    sent = []
    assert stop_group(proc, escalation(0.3, 0.3), sent.append) == -signal.SIGKILL
    assert sent == [signal.SIGINT, signal.SIGTERM, signal.SIGKILL]


def test_helpers_left_in_the_group_do_not_outlive_their_leader():
    proc = _child('''
import subprocess, sys
helper = subprocess.Popen([sys.executable, '-c',
    'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)'])
print('ready', flush=True)
print(helper.pid, flush=True)
''')
    helper = int(proc.stdout.readline())
    proc.wait(10)                     # the leader is gone, its helper is still in the group
    os.kill(helper, 0)
    assert stop_group(proc, escalation(0.3, 0.3)) == 0
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        try:
            os.kill(helper, 0)
        except ProcessLookupError:
            break
        if open(f'/proc/{helper}/stat').read().split(') ')[1][0] == 'Z':
            break                      # a zombie of its reaper (init): it is dead
        time.sleep(0.05)
    else:
        raise AssertionError(f'helper {helper} outlived the group stop')
