"""The disk side of the recorder: a bounded queue drained by one writer thread (ROS-free).

Subscription callbacks only append (topic, bytes, times) to the queue, so the executor
never waits on compression or disk. The queue is bounded; a message that finds it full is
dropped and counted per topic, never silently lost.

A failure of the file itself (OSError: ENOSPC, EIO, ...) ends the writing: the thread
keeps `failure` (errno name, file, message), tries to finish the file (footer, metadata)
as far as the disk allows, and drops and counts every later message; the node reports
it on /rosout and in its exit code. A bad single message (e.g. an unknown type) is
counted in write_errors and does not stop the others.
"""
from __future__ import annotations

import collections
import threading
from dataclasses import dataclass, field

from eco_bag.mcap_bag import BagWriter, TopicInfo
from eco_common.files import describe_os_error


class SequenceGaps:
    """Samples lost before the recorder saw them, from the publisher's sequence numbers.

    Valid for a topic with one publisher only (numbers of several writers interleave); a
    number that does not increase means a new writer or a restart, and resynchronises.
    """

    __slots__ = ('last', 'missing')

    def __init__(self):
        self.last: int | None = None
        self.missing = 0

    def observe(self, sequence: int | None):
        if sequence is None:
            return
        last = self.last
        if last is not None and sequence > last + 1:
            self.missing += sequence - last - 1
        self.last = sequence

    def resync(self):
        self.last = None


@dataclass
class RecordingStats:
    received: int = 0
    written: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    write_errors: int = 0
    last_error: str = ''
    max_queue: int = 0
    gaps: dict[str, SequenceGaps] = field(default_factory=dict)
    failure: str = ''      # why writing stopped (the file failed), '' while it works

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    @property
    def transport_gaps(self) -> int:
        return sum(g.missing for g in self.gaps.values())

    def as_dict(self) -> dict[str, str]:
        return {'received': str(self.received), 'written': str(self.written),
                'dropped': str(self.dropped_total), 'write_errors': str(self.write_errors),
                'max_queue': str(self.max_queue),
                'dropped_by_topic': ','.join(f'{k}={v}' for k, v in sorted(self.dropped.items())),
                'transport_gaps': str(self.transport_gaps),
                'transport_gaps_by_topic': ','.join(
                    f'{k}={g.missing}' for k, g in sorted(self.gaps.items()) if g.missing),
                'failure': self.failure}


# Exit code of a recorder whose file failed (disk full, I/O error); documented in
# docs/packages/eval_recorder.md and read by eco-run.
WRITE_FAILED_EXIT = 3


class RecordingThread:
    """Owns the BagWriter; everything that touches it runs on this thread."""

    def __init__(self, bag: BagWriter, max_queue: int = 200_000):
        self.bag = bag
        self.stats = RecordingStats()
        self._max_queue = max_queue
        self._queue: collections.deque = collections.deque()
        self._pending_topics: collections.deque = collections.deque()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='bag-writer', daemon=True)
        self._thread.start()

    def add_topic(self, info: TopicInfo):
        # Topics go through the same thread so channel registration and messages stay ordered.
        self._pending_topics.append(info)
        self._queue.append(None)
        self._wake.set()

    @property
    def failure(self) -> str:
        return self.stats.failure

    def push(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int):
        self.stats.received += 1
        depth = len(self._queue)
        if depth >= self._max_queue or self.stats.failure:
            self.stats.dropped[topic] = self.stats.dropped.get(topic, 0) + 1
            return
        if depth > self.stats.max_queue:
            self.stats.max_queue = depth
        self._queue.append((topic, data, log_time_ns, publish_time_ns))
        if depth == 0:
            self._wake.set()

    def add_metadata(self, name: str, data: dict[str, str]):
        self._queue.append(('__metadata__', name, data))
        self._wake.set()

    def close(self, timeout: float = 30.0):
        """Drain what is queued, finish the bag (footer, metadata.yaml), join the thread."""
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise RuntimeError('bag writer did not finish within '
                               f'{timeout} s; {len(self._queue)} messages still queued')

    def _fail(self, err: OSError, what: str):
        if not self.stats.failure:
            self.stats.failure = describe_os_error(err, what)
            self.stats.last_error = self.stats.failure

    def _drain(self):
        queue = self._queue
        bag = self.bag
        while queue and not self.stats.failure:
            item = queue.popleft()
            try:
                if item is None:
                    bag.add_topic(self._pending_topics.popleft())
                elif item[0] == '__metadata__':
                    bag.add_metadata(item[1], item[2])
                else:
                    bag.write(*item)
                    self.stats.written += 1
            except OSError as err:
                self._fail(err, f'writing {bag.directory}')
            except Exception as err:  # noqa: BLE001 - a bad topic must not stop the others
                self.stats.write_errors += 1
                self.stats.last_error = f'{type(err).__name__}: {err}'
        if self.stats.failure:
            for item in queue:  # the file is gone: what is queued is lost, and counted
                if item is not None and item[0] != '__metadata__':
                    self.stats.dropped[item[0]] = self.stats.dropped.get(item[0], 0) + 1
            queue.clear()

    def _run(self):
        try:
            while not self._stop.is_set():
                self._wake.wait(0.1)
                self._wake.clear()
                self._drain()
                if not self.stats.failure:
                    try:
                        self.bag.flush_if_due()
                    except OSError as err:
                        self._fail(err, f'writing {self.bag.directory}')
            self._drain()
        finally:
            self._finish()

    def _finish(self):
        """Footer, summary and metadata.yaml; after a failure, as much as the disk takes."""
        try:
            if not self.stats.failure:
                self.bag.add_metadata('eco_recorder', self.stats.as_dict())
            self.bag.close()
        except OSError as err:
            self._fail(err, f'finishing {self.bag.directory}')
            self.bag.abandon()

