"""ensure_thread_rt_priority: only the calling thread, never lowered, 0 leaves it alone."""
from __future__ import annotations

import os
import threading

import pytest
from eco_common.realtime import ensure_thread_rt_priority


def _in_thread(fn):
    out = {}
    th = threading.Thread(target=lambda: out.update(result=fn()))
    th.start()
    th.join()
    return out['result']


def _rr_permitted() -> bool:
    def probe():
        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(1))
        except PermissionError:
            return False
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        return True
    return _in_thread(probe)


def test_zero_leaves_the_scheduling_as_inherited():
    assert ensure_thread_rt_priority(0) == 'scheduling as inherited'


def test_only_the_calling_thread_is_raised_and_never_lowered():
    if not _rr_permitted():
        pytest.skip('no privilege for SCHED_RR here')

    def run():
        text = ensure_thread_rt_priority(7)
        got = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
        kept = ensure_thread_rt_priority(3)  # already higher: unchanged
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        return text, got, kept
    text, got, kept = _in_thread(run)
    assert text == 'SCHED_RR priority 7' and got == (os.SCHED_RR, 7)
    assert kept == 'SCHED_RR priority 7 (inherited, >= 3)'
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the test's own thread: unchanged
