"""Process output that cannot kill the process: a full disk drops lines, it does not crash.

Every bench process writes its log to stdout/stderr, which eco-run and launch redirect
into <run_dir>/logs/. On a full disk (ENOSPC), a closed pipe (EPIPE) or a gone terminal
(EIO) a plain `print` raises OSError, and the simulated vehicle died of its once-a-second
status line. `install()` wraps sys.stdout and sys.stderr so that a failed write or flush is
dropped and counted instead; the vehicle and the control path go on. `dropped()` says how
many writes were lost, so a process can report it once the disk is back.
"""
from __future__ import annotations

import errno
import io
import sys

# Failures of the medium, not of the program: dropping the line is the safe reaction.
DROPPABLE = frozenset({errno.ENOSPC, errno.EPIPE, errno.EIO, errno.EDQUOT, errno.EFBIG,
                       errno.EBADF})


def droppable(err: OSError) -> bool:
    """Is this a failure of the medium (drop the write) rather than of the program?"""
    return err.errno in DROPPABLE


class DroppingStream(io.TextIOBase):
    """A text stream that forwards to `target` and drops writes the medium refuses."""

    def __init__(self, target):
        self._target = target
        self.dropped_writes = 0
        self.last_error: OSError | None = None

    def _failed(self, err: OSError) -> None:
        if not droppable(err):
            raise err
        self.dropped_writes += 1
        self.last_error = err

    def write(self, text: str) -> int:
        try:
            return self._target.write(text)
        except OSError as err:
            self._failed(err)
            return len(text)

    def flush(self) -> None:
        try:
            self._target.flush()
        except OSError as err:
            self._failed(err)

    def fileno(self) -> int:
        return self._target.fileno()

    def isatty(self) -> bool:
        try:
            return self._target.isatty()
        except (OSError, ValueError):
            return False

    @property
    def encoding(self):
        return getattr(self._target, 'encoding', 'utf-8')

    def writable(self) -> bool:
        return True


def install() -> None:
    """Wrap sys.stdout and sys.stderr (idempotent)."""
    for name in ('stdout', 'stderr'):
        stream = getattr(sys, name)
        if stream is not None and not isinstance(stream, DroppingStream):
            setattr(sys, name, DroppingStream(stream))


def dropped() -> int:
    """Writes lost on stdout and stderr since install()."""
    return sum(s.dropped_writes for s in (sys.stdout, sys.stderr)
               if isinstance(s, DroppingStream))


def report_dropped(program: str) -> None:
    """The last line of a process: how many log writes were lost, if any.

    Written to the wrapped sys.stderr, so on a disk that is still full it is dropped as
    well, and never raises (sys.__stderr__ would: the simulated ECU died of that line).
    """
    count = dropped()
    if count:
        print(f'[{program}] {count} log writes were dropped (disk full or output gone)',
              file=sys.stderr, flush=True)
