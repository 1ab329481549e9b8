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


def test_the_launcher_asks_through_the_environment():
    from eco_common.realtime import scheduling_env
    assert scheduling_env(12, -5) == {'ECO_RT_PRIORITY': '12', 'ECO_NICE': '-5'}
    assert scheduling_env(0, 0) == {}


def test_nothing_asked_or_a_malformed_request_changes_nothing():
    from eco_common.realtime import apply_own_scheduling

    def run(environ):
        text = apply_own_scheduling(environ)
        return text, os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0)
    before = (os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0))
    assert _in_thread(lambda: run({})) == ('', *before)
    assert _in_thread(lambda: run({'ECO_RT_PRIORITY': 'high', 'ECO_NICE': ''})) == ('', *before)


def test_the_process_takes_what_it_was_asked():
    from eco_common.realtime import apply_own_scheduling

    def run():
        text = apply_own_scheduling({'ECO_RT_PRIORITY': '6', 'ECO_NICE': '4'})
        got = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        return text, got
    text, got = _in_thread(run)
    if _rr_permitted():
        assert (text, got) == ('SCHED_RR priority 6', (os.SCHED_RR, 6))
    else:  # the named fallback: niceness
        assert text.startswith('SCHED_RR 6 not permitted') and text.endswith('nice 4')
