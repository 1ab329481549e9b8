"""eco_common.detached_publisher: publish() never makes the caller, or any other thread of
the process, wait on the middleware (the tracker's /control/status, 2026-12-25)."""
from __future__ import annotations

import ctypes
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from eco_common.detached_publisher import DetachedPublisher, _rcl
from eco_common.testing import spin_for
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def _status(i: int) -> DiagnosticArray:
    return DiagnosticArray(status=[DiagnosticStatus(name='tracker', message=str(i))])


def _node(ros, name):
    from rclpy.node import Node
    context, executor, add = ros
    return add(Node(name, context=context)), executor


def test_samples_go_out_in_order_through_the_real_middleware(ros):
    node, executor = _node(ros, 'detached_publisher_probe')
    got = []
    node.create_subscription(DiagnosticArray, '/probe', lambda m: got.append(m.status[0].message),
                             RELIABLE)
    out = DetachedPublisher(node.create_publisher(DiagnosticArray, '/probe', RELIABLE))
    spin_for(executor, 0.5)   # matched
    for i in range(60):
        out.publish(_status(i))
    deadline = time.monotonic() + 5.0
    while len(got) < 60 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert got == [str(i) for i in range(60)]
    # counted once the call has returned, which may be after the sample arrived: read the
    # counts after close() has joined the thread (a fresh-clone suite read 59)
    assert out.close()
    assert (out.published, out.failed, out.dropped) == (60, 0, 0)
    assert out.longest_call_s > 0.0
    # the GIL is released for the call: ctypes does so for a CDLL, not for a PyDLL
    assert not isinstance(_rcl(), ctypes.PyDLL)


def _longest_tick_gap_while(publish_all) -> float:
    """The longest gap of a thread that ticks every 5 ms while publish_all() runs and for
    0.4 s after it, as the tracker's CAN command thread would tick."""
    gaps, stop = [], threading.Event()

    def tick():
        last = time.monotonic()
        while not stop.is_set():
            time.sleep(0.005)
            now = time.monotonic()
            gaps.append(now - last)
            last = now
    ticker = threading.Thread(target=tick)
    ticker.start()
    publish_all()
    time.sleep(0.4)
    stop.set()
    ticker.join()
    return max(gaps)


def test_a_publish_the_middleware_holds_holds_no_other_thread(ros):
    """The middleware's wait is played by usleep(300 ms) called the way the real call is
    (ctypes CDLL, the GIL released): the caller returns at once and the other thread keeps
    its period. Called with the GIL held (PyDLL, as rclpy's own publish calls rcl_publish)
    the same wait stops the other thread for the whole 300 ms."""
    node, _ = _node(ros, 'detached_publisher_block')
    publisher = node.create_publisher(DiagnosticArray, '/probe_block', RELIABLE)
    for library, stalls in ((ctypes.CDLL(None), False), (ctypes.PyDLL(None), True)):
        usleep = library.usleep
        usleep.argtypes = [ctypes.c_uint]

        def blocked_middleware(_pointer, _data, usleep=usleep):
            usleep(300_000)
            return 0
        out = DetachedPublisher(publisher, send=blocked_middleware)
        calls = []

        def publish_all(out=out, calls=calls):
            for i in range(3):
                t0 = time.monotonic()
                out.publish(_status(i))
                calls.append(time.monotonic() - t0)
                time.sleep(0.02)
        gap = _longest_tick_gap_while(publish_all)
        if stalls:
            assert gap > 0.25, gap
        else:
            assert gap < 0.1, gap
            assert max(calls) < 0.01, calls
        assert out.close(timeout_s=2.0)
        assert out.published == 3


def test_a_full_queue_drops_the_oldest_and_counts_it(ros):
    node, _ = _node(ros, 'detached_publisher_full')
    publisher = node.create_publisher(DiagnosticArray, '/probe_full', RELIABLE)
    taken, release, sent = threading.Event(), threading.Event(), []

    def slow_middleware(_pointer, data):
        taken.set()
        release.wait(5.0)
        sent.append(deserialize_message(data, DiagnosticArray).status[0].message)
        return 0
    out = DetachedPublisher(publisher, depth=3, send=slow_middleware)
    out.publish(_status(0))
    assert taken.wait(2.0)   # 0 is in the middleware; 1..9 queue behind it
    for i in range(1, 10):
        out.publish(_status(i))
    release.set()
    assert out.close(timeout_s=2.0)
    assert sent == ['0', '7', '8', '9']
    assert (out.published, out.dropped) == (4, 6)


def test_a_destroyed_publisher_is_a_count_not_a_traceback(ros, capfd):
    node, _ = _node(ros, 'detached_publisher_gone')
    publisher = node.create_publisher(DiagnosticArray, '/probe_gone', RELIABLE)
    out = DetachedPublisher(publisher)
    node.destroy_publisher(publisher)
    out.publish(_status(0))
    assert out.close()
    assert (out.published, out.failed) == (0, 1)
    out.publish(_status(1))   # after close: ignored
    assert out.failed == 1
    assert 'Traceback' not in capfd.readouterr().err
