"""Real-time priority (Linux): for a control-path process, and for one thread in it.

Under normal scheduling a thread that wakes for each CAN frame can wait on the CPU run
queue behind everything else on a loaded host (the bridge's receive thread waited up to
~480 ms while its process was runnable, and /vehicle/odom stalled). With sched_autogroup (on by
default), each session is one scheduling group and a process's niceness does not count
against other sessions; a real-time policy does. eco-run starts the control path with
SCHED_RR (the card's `control_rt_priority`, one step per role) and every thread inherits
it: the executor's, the DDS middleware's. `ensure_thread_rt_priority` puts the calling
thread at a given SCHED_RR priority (or leaves it where it already is higher). The thread
runs for well under a millisecond per frame; the kernel's RT throttling
(sched_rt_runtime_us) bounds a runaway.

A process takes its priority itself (`apply_own_scheduling`, from ECO_RT_PRIORITY and
ECO_NICE that its launcher sets), after its imports and before its first thread. Applied
from outside right after the exec, as eco-run did, the interpreter's start-up (1-2 s of
imports) ran at real-time priority: the ECU sim starting beside the bridge held both cores
of a 2-core host, and the tracker, at the same priority, waited out whole 100 ms
round-robin slices (strace: a 15 ms timed wait that returned 78 ms late; 98-330 ms control
gaps in the start-up of most runs beside a CPU hog). A launcher that applies it after the
process has started threads (ros2 launch's ProcessStarted event comes late) reaches only
the main thread.
"""
from __future__ import annotations

import os

RT_PRIORITY_ENV = 'ECO_RT_PRIORITY'
NICE_ENV = 'ECO_NICE'

_RT_POLICIES = {getattr(os, 'SCHED_RR', -1): 'SCHED_RR', getattr(os, 'SCHED_FIFO', -2): 'SCHED_FIFO'}


def ensure_thread_rt_priority(priority: int) -> str:
    """Run the calling thread at SCHED_RR `priority` at least; what was done, as text.

    0 leaves the scheduling as inherited. Without the privilege nothing changes and the
    text says so.
    """
    if priority <= 0 or not hasattr(os, 'sched_getscheduler'):
        return 'scheduling as inherited'
    policy = os.sched_getscheduler(0)  # 0: the calling thread
    current = os.sched_getparam(0).sched_priority if policy in _RT_POLICIES else 0
    if policy in _RT_POLICIES and current >= priority:
        return f'{_RT_POLICIES[policy]} priority {current} (inherited, >= {priority})'
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(priority))
    except OSError as err:
        return f'SCHED_RR {priority} not permitted ({err.strerror}); scheduling as inherited'
    return f'SCHED_RR priority {priority}'


def scheduling_env(rt_priority: int, nice: int) -> dict[str, str]:
    """The environment that tells a bench process which scheduling to take at start-up."""
    env = {}
    if rt_priority > 0:
        env[RT_PRIORITY_ENV] = str(int(rt_priority))
    if nice:
        env[NICE_ENV] = str(int(nice))
    return env


def _env_int(environ, name: str) -> int:
    text = environ.get(name, '').strip()
    try:
        return int(text) if text else 0
    except ValueError:
        return 0  # a malformed value is no request: the process runs as started


def apply_own_scheduling(environ=None) -> str:
    """Take the scheduling the launcher asked for (ECO_RT_PRIORITY, else ECO_NICE) for the
    calling thread, which every thread started later inherits; what was done, as text, or
    '' when nothing was asked. Call it once the imports are done, before any thread."""
    environ = os.environ if environ is None else environ
    rt_priority, nice = _env_int(environ, RT_PRIORITY_ENV), _env_int(environ, NICE_ENV)
    done = []
    if rt_priority > 0:
        text = ensure_thread_rt_priority(rt_priority)
        if 'not permitted' not in text:
            return text
        done.append(text.split(';')[0])
    if nice:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, nice)  # Linux: the calling thread
            done.append(f'nice {nice}')
        except OSError as err:
            done.append(f'nice {nice} not permitted ({err.strerror})')
    return '; '.join(done)
