"""The one entry-point pattern of every bench executable (Jazzy shutdown semantics)."""
from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from eco_common.params import ParameterError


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
        if executor is None:
            rclpy.spin(node)
        else:
            executor.add_node(node)
            executor.spin()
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
