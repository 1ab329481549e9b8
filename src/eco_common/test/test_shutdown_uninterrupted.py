"""eco_common.shutdown.uninterrupted with a real SIGINT to this process: the first signal's
KeyboardInterrupt waits for the end of the block, and only the main thread's block counts."""
from __future__ import annotations

import os
import signal
import threading
import time

import pytest
from eco_common.shutdown import ShutdownGuard, uninterrupted


def _wait_for(condition, timeout=2.0):
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.001)


def test_the_interrupt_waits_for_the_end_of_the_block():
    guard = ShutdownGuard('test', deadline_s=0).install()   # the autouse fixture restores
    steps = []
    with pytest.raises(KeyboardInterrupt):
        with uninterrupted():
            os.kill(os.getpid(), signal.SIGINT)
            _wait_for(lambda: guard.requested)   # the handler has run, here, in the block
            steps.append('after the signal')
            with uninterrupted():                # nested: only the outermost raises
                steps.append('inner')
            steps.append('end of the block')
    assert steps == ['after the signal', 'inner', 'end of the block']
    assert guard.requested and guard.first_signal == signal.SIGINT


def test_outside_a_block_the_interrupt_is_immediate():
    ShutdownGuard('test', deadline_s=0).install()
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(2.0)                          # interrupted long before this ends
    with uninterrupted():
        pass                                     # nothing is owed afterwards


def test_another_threads_block_does_not_delay_the_main_thread():
    ShutdownGuard('test', deadline_s=0).install()
    inside, release = threading.Event(), threading.Event()

    def worker():
        with uninterrupted():
            inside.set()
            release.wait(5)
    thread = threading.Thread(target=worker)
    thread.start()
    inside.wait(5)
    try:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(2.0)
    finally:
        release.set()
        thread.join(5)
