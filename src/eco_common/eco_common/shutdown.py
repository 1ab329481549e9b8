"""One rule for SIGINT/SIGTERM in every bench process (ROS-free).

The first signal starts an orderly shutdown; every later one is ignored (and said so on
stderr) while the cleanup runs, so a terminal Ctrl-C that reaches the whole process group
and the SIGINT a supervisor (eco-run, ros2 launch) sends right after it cannot interrupt
the cleanup, e.g. the recorder writing the end of its MCAP. The cleanup is bounded: a
process still cleaning up `deadline_s` after shutdown began exits with `deadline_code`.

Install the guard before `rclpy.init`: rclpy's own handler (which wakes the executor and
shuts the context down) then chains to it.
"""
from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)

# Per thread: how deep in `uninterrupted()` blocks it is, and whether a KeyboardInterrupt
# is owed. Python runs signal handlers in the main thread, so the guard reads the main
# thread's entry; another thread's block never delays the main thread's interrupt.
_blocks = threading.local()


@contextmanager
def uninterrupted():
    """A block the first signal's KeyboardInterrupt must not split, e.g. a CAN frame handed
    to the bus and its rolling counter committed: split there, the frame is out, the counter
    is not, and the shutdown frames repeat it, which the ECU takes for a second sender
    (COUNTER_CONFLICT, FAULT) instead of an orderly disable. The interrupt is raised when
    the outermost block ends."""
    depth = getattr(_blocks, 'depth', 0)
    _blocks.depth = depth + 1
    try:
        yield
    finally:
        _blocks.depth = depth
        if depth == 0 and getattr(_blocks, 'owed', False):
            _blocks.owed = False
            raise KeyboardInterrupt


def _say(text: str) -> None:
    # os.write, not print: a signal handler may run while print holds the stream's lock.
    try:
        os.write(2, text.encode() + b'\n')
    except OSError:
        pass  # stderr gone or disk full: the signal is still handled


class ShutdownGuard:
    """Signal handler: the first signal requests shutdown, later ones are ignored."""

    def __init__(self, name: str, deadline_s: float = 10.0, raise_first: bool = True,
                 deadline_code: int = 1):
        self.name = name
        self.deadline_s = deadline_s
        self.raise_first = raise_first
        self.deadline_code = deadline_code
        self.count = 0
        self.first_signal: int | None = None
        self.shutting_down = False
        self._timer: threading.Timer | None = None
        self._previous: dict = {}

    @property
    def requested(self) -> bool:
        return self.count > 0

    def install(self, signals=SIGNALS) -> ShutdownGuard:
        self._previous = {sig: signal.signal(sig, self) for sig in signals}
        return self

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def __call__(self, signum, frame) -> None:
        self.count += 1
        if self.count == 1 and not self.shutting_down:
            self.first_signal = signum
            self.begin()
            if self.raise_first:
                if getattr(_blocks, 'depth', 0):
                    _blocks.owed = True  # raised when the uninterrupted block ends
                    return
                raise KeyboardInterrupt
            return
        _say(f'[{self.name}] {signal.Signals(signum).name} ignored: shutting down '
             f'(at most {self.deadline_s:.0f} s)')

    def begin(self) -> None:
        """Shutdown has started (signal or not): later signals are ignored, time is bounded."""
        if self.shutting_down:
            return
        self.shutting_down = True
        if self.deadline_s > 0:
            self._timer = threading.Timer(self.deadline_s, self._expire)
            self._timer.daemon = True
            self._timer.start()

    def done(self) -> None:
        """Cleanup finished: signals are ignored from now to the exit (the interpreter would
        otherwise restore the default action, and a late SIGINT would kill it mid-exit)."""
        for sig in self._previous or dict.fromkeys(SIGNALS):
            signal.signal(sig, signal.SIG_IGN)
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _expire(self) -> None:
        _say(f'[{self.name}] cleanup did not finish within {self.deadline_s:.0f} s; exiting')
        os._exit(self.deadline_code)
