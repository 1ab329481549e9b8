"""Helpers for the tests of nodes (the bench's and a plugin author's): an rclpy graph of
its own for in-process nodes, a free UDP port, spinning for a while, and the one-line
error check. rclpy is imported inside the functions: eco_common stays importable without
ROS."""
from __future__ import annotations

import random
import socket
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def ros_graph() -> Iterator[tuple]:
    """(context, executor, add): a context on a random domain of its own (a latched document
    left on the default domain by another test must not reach this one's probes); `add(node)`
    spins the node with the executor. At the end every node is closed (its `close()`, where
    it has one), destroyed, and the context shut down."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.randint(101, 200))
    executor = SingleThreadedExecutor(context=context)
    nodes = []

    def add(node):
        nodes.append(node)
        executor.add_node(node)
        return node

    try:
        yield context, executor, add
    finally:
        for node in nodes:
            executor.remove_node(node)
            if callable(getattr(node, 'close', None)):
                node.close()
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def spin_for(executor, seconds: float, every: Callable[[], None] | None = None,
             period: float = 0.02) -> None:
    """Spin `executor` for `seconds` of wall time, calling `every` each `period`."""
    end = time.monotonic() + seconds
    next_call = time.monotonic()
    while time.monotonic() < end:
        if every is not None and time.monotonic() >= next_call:
            every()
            next_call += period
        executor.spin_once(timeout_sec=0.005)


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing holds now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def one_line(stderr: str) -> str:
    """The single non-empty line of `stderr`, asserting that there is exactly one and no
    traceback: how every bad input must be reported."""
    assert 'Traceback' not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    return lines[0]
