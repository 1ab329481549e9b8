"""Real-time priority for one thread (Linux): the thread that carries a periodic stream.

Under normal scheduling a thread that wakes for each CAN frame can wait on the CPU run
queue behind everything else on a loaded host (the bridge's receive thread waited up to
~480 ms while its process was runnable, and /vehicle/odom stalled). With sched_autogroup (on by
default), each session is one scheduling group and a process's niceness does not count
against other sessions; a real-time policy does. eco-run starts the control path with
SCHED_RR at the card's `control_rt_priority`, and every thread inherits it: the
executor's, the DDS middleware's. `ensure_thread_rt_priority` puts the calling thread at
a given SCHED_RR priority (or leaves it where it already is higher). The thread runs for
well under a millisecond per frame; the kernel's RT throttling (sched_rt_runtime_us) bounds
a runaway.
"""
from __future__ import annotations

import os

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
