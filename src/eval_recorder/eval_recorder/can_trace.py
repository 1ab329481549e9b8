"""CAN trace beside the bag: python-can bus -> can.log in candump format.

Frame timestamps are the bus's receive times: SocketCAN kernel stamps or, on the UDP
multicast transport, time.time() at reception. Both are wall-clock seconds since the
epoch, the clock the bag's log_time uses in full-graph runs (ROS time = wall time), so
the two files line up without conversion. The file is flushed every second, so a killed
recorder loses at most that much of the trace.
"""
from __future__ import annotations

import threading
import time
from pathlib import Path

import can
from dbw_can_bridge.transport import CanTransport, open_bus


class CanTrace:
    """Log every frame on `transport` to `path` (candump -L format) on a background thread."""

    def __init__(self, transport: CanTransport, path: str | Path, flush_interval_s: float = 1.0):
        self.path = Path(path)
        self.transport = transport
        self.frames = 0
        self.error = ''
        self._bus = open_bus(transport)
        self._writer = can.CanutilsLogWriter(str(self.path), channel=transport.channel)
        self._flush_interval = flush_interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='can-trace', daemon=True)
        self._thread.start()

    def _run(self):
        last_flush = time.monotonic()
        try:
            while not self._stop.is_set():
                msg = self._bus.recv(timeout=0.1)
                if msg is not None:
                    self._writer.on_message_received(msg)
                    self.frames += 1
                now = time.monotonic()
                if now - last_flush >= self._flush_interval:
                    self._writer.file.flush()
                    last_flush = now
        except (can.CanError, OSError, ValueError) as err:
            self.error = f'{type(err).__name__}: {err}'

    def close(self):
        """Stop the thread, flush and close can.log, release the bus; never raises OSError.

        A write failure (e.g. ENOSPC) is kept in `error`.
        """
        self._stop.set()
        self._thread.join(2.0)
        try:
            self._writer.stop()
        except (OSError, ValueError) as err:
            self.error = self.error or f'{type(err).__name__}: {err}'
        finally:
            self._bus.shutdown()
