"""Stopping a child process group in escalating steps (ROS-free).

Every bench supervisor (eco-run, eco-replan, the test isolation) stops a child the same
way: a signal to its whole process group, a wait, the next signal, and at the end a
SIGKILL to the group, so helpers a child left behind (its leader gone) do not outlive it.
"""
from __future__ import annotations

import os
import signal
import subprocess
from collections.abc import Callable, Sequence

# SIGINT first (a ROS node's orderly shutdown, the recorder closing its MCAP), then
# SIGTERM, then SIGKILL; each with the time it gets
KILL_WAIT_S = 5.0


def escalation(grace_s: float, term_s: float) -> tuple[tuple[int, float], ...]:
    return ((signal.SIGINT, grace_s), (signal.SIGTERM, term_s), (signal.SIGKILL, KILL_WAIT_S))


def signal_group(pid: int, sig: int) -> bool:
    """Send `sig` to the process group led by `pid`; False when it has ended."""
    try:
        os.killpg(pid, sig)
    except ProcessLookupError:
        return False
    return True


def stop_group(proc: subprocess.Popen, steps: Sequence[tuple[int, float]],
               on_signal: Callable[[int], None] | None = None) -> int | None:
    """Send each (signal, wait) step to the process group until `proc` has exited, then
    SIGKILL what is left of the group. Returns the exit code (None if it never exited)."""
    for sig, wait in steps:
        if proc.poll() is not None:
            break
        if not signal_group(proc.pid, sig):
            break
        if on_signal is not None:
            on_signal(sig)
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            continue
    signal_group(proc.pid, signal.SIGKILL)
    return proc.poll()
