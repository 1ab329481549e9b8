"""A publisher whose publish() never waits on the middleware, for the control path.

rclpy's Publisher.publish calls rcl_publish with the GIL held. When Fast DDS makes that
call wait (its writer busy matching a reader, or answering one), every Python thread of
the process waits with it. On this host such waits reach ~330 ms (`tools/bench-control-gaps`
prints each run's `status_publish_max_ms`), three times the ECU's 100 ms command timeout;
docs/BENCHMARKS.md has the figures and docs/DECISIONS.md the stall CI failed on.

Here publish() serializes the message in the caller (rclpy.serialization, tens of µs for
a status) and queues the bytes; one thread hands them to rcl_publish_serialized_message
through ctypes, which releases the GIL for the call: a blocked middleware blocks only
that thread. Samples go out in order; when the queue is full the oldest is dropped and
counted (`dropped`), so the newest state always goes out. The call's longest duration is
kept (`longest_call_s`) so a run's status shows what the middleware cost.
"""
from __future__ import annotations

import collections
import ctypes
import ctypes.util
import threading
import time
from collections.abc import Callable

from rclpy.serialization import serialize_message

RCL_RET_OK = 0
DEFAULT_DEPTH = 100  # 2 s of the tracker's 50 Hz status


class _Allocator(ctypes.Structure):
    # rcutils_allocator_t: unused by a publish, but part of the message struct's layout
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class SerializedMessage(ctypes.Structure):
    """rcl_serialized_message_t (rcutils_uint8_array_t), as rclpy's publish_raw fills it."""
    _fields_ = [('buffer', ctypes.c_char_p), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


def _rcl() -> ctypes.CDLL:
    # CDLL, not PyDLL: ctypes releases the GIL for the call. The library is the one rclpy
    # has already loaded (the dynamic loader returns it by its soname).
    return ctypes.CDLL(ctypes.util.find_library('rcl') or 'librcl.so')


def rcl_publish_serialized() -> Callable[[int, bytes], int]:
    """rcl_publish_serialized_message(publisher, message, NULL) on raw bytes; its rcl_ret_t."""
    function = _rcl().rcl_publish_serialized_message
    function.argtypes = [ctypes.c_void_p, ctypes.POINTER(SerializedMessage), ctypes.c_void_p]
    function.restype = ctypes.c_int

    def send(publisher_pointer: int, data: bytes) -> int:
        message = SerializedMessage(data, len(data), len(data), _Allocator())
        return function(publisher_pointer, ctypes.byref(message), None)
    return send


class DetachedPublisher:
    """publish() queues; a thread publishes. Call close() before the node is destroyed."""

    def __init__(self, publisher, depth: int = DEFAULT_DEPTH,
                 send: Callable[[int, bytes], int] | None = None):
        self.publisher = publisher
        self._send = send or rcl_publish_serialized()
        # full: append drops the oldest sample, so the newest state always goes out
        self._queue: collections.deque[bytes] = collections.deque(maxlen=depth)
        self._ready = threading.Condition()
        self._closed = False
        self.published = 0
        self.dropped = 0
        self.failed = 0
        self.longest_call_s = 0.0
        self._thread = threading.Thread(target=self._run, daemon=True,
                                        name=f'publish {publisher.topic_name}')
        self._thread.start()

    def publish(self, msg) -> None:
        data = serialize_message(msg)
        with self._ready:
            if self._closed:
                return
            if len(self._queue) == self._queue.maxlen:
                self.dropped += 1
            self._queue.append(data)
            self._ready.notify()

    def _run(self) -> None:
        while True:
            with self._ready:
                while not self._queue and not self._closed:
                    self._ready.wait()
                if not self._queue:
                    return  # closed and drained
                data = self._queue.popleft()
            t0 = time.monotonic()
            try:
                # `with handle` keeps the rcl publisher alive for the call (rclpy's idiom)
                handle = self.publisher.handle
                with handle:
                    ret = self._send(handle.pointer, data)
            except Exception:  # noqa: BLE001 - a destroyed publisher: counted, never raised
                ret = -1
            self.longest_call_s = max(self.longest_call_s, time.monotonic() - t0)
            if ret == RCL_RET_OK:
                self.published += 1
            else:
                self.failed += 1

    def close(self, timeout_s: float = 1.0) -> bool:
        """Publish what is queued (for at most timeout_s), then stop; True if it stopped."""
        with self._ready:
            self._closed = True
            self._ready.notify()
        self._thread.join(timeout_s)
        return not self._thread.is_alive()
