"""The one entry-point pattern of every bench executable (Jazzy shutdown semantics)."""
from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from eco_common.params import ParameterError
from eco_common.shutdown import uninterrupted

# The longest one spin_once waits before the loop looks at the context again: a backstop
# only, since rclpy's signal handler wakes the wait at once (measured: 0.7 ms).
SPIN_WAKE_S = 0.5


def spin(executor) -> None:
    """executor.spin(), one spin_once at a time inside shutdown.uninterrupted(): the first
    signal's KeyboardInterrupt is raised between two spin_once calls, never inside rclpy's
    own bookkeeping. Raised inside rclpy's Future.__init__ it left a half-built Task whose
    __del__ printed an AttributeError traceback into the node's log (test_launch's disk-full
    run caught one, 2026-12-24). The loop ends when the context is shut down (rclpy's
    handler does that on the signal) or with the deferred interrupt."""
    while executor.context.ok():
        with uninterrupted():
            executor.spin_once(timeout_sec=SPIN_WAKE_S)


def run_node(make_node: Callable[[], object], args=None, executor=None,
             shutdown_timeout_s: float = 10.0) -> int:
    """Init rclpy, build the node, spin until Ctrl-C or external shutdown, clean up.

    A ParameterError at start-up is printed with its reason and gives exit code 2, so a
    supervisor can tell a bad configuration from a crash. stdout/stderr are wrapped by
    eco_common.safe_output: a log line the disk refuses is dropped and counted, and the
    count is the last line.
    SIGINT/SIGTERM: the first ends the spin, later ones are ignored while `close()` runs,
    for at most `shutdown_timeout_s` (eco_common.shutdown). A node may set `exit_code`
    (e.g. the recorder after a write failure); it is returned after the clean-up.
    """
    from eco_common import safe_output
    from eco_common.realtime import apply_own_scheduling
    from eco_common.shutdown import ShutdownGuard
    safe_output.install()  # a full disk drops log lines; it does not stop the node
    program = sys.argv[0].rsplit('/', 1)[-1] or 'node'
    guard = ShutdownGuard(program, shutdown_timeout_s).install()  # before init: rclpy chains to it
    # The imports are done and no thread is running yet: the middleware's threads, started
    # by rclpy.init, inherit this (eco_common.realtime).
    scheduling = apply_own_scheduling()
    if scheduling:
        print(f'[{program}] scheduling: {scheduling}', file=sys.stderr, flush=True)
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = make_node()
        executor = SingleThreadedExecutor() if executor is None else executor
        executor.add_node(node)
        spin(executor)
    except ParameterError as err:
        print(f'[fatal] {err}', file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not guard.requested:  # else: a signal during start-up invalidated the context
            raise
    finally:
        guard.begin()
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        guard.done()
        safe_output.report_dropped(program)
    return code or int(getattr(node, 'exit_code', 0) or 0)
