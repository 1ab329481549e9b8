"""The one entry-point pattern of every bench executable (Jazzy shutdown semantics)."""
from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from eco_common.params import ParameterError


def run_node(make_node: Callable[[], object], args=None, executor=None) -> int:
    """Init rclpy, build the node, spin until Ctrl-C or external shutdown, clean up.

    A ParameterError at start-up is printed with its reason and gives exit code 2, so a
    supervisor can tell a bad configuration from a crash.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        if executor is None:
            rclpy.spin(node)
        else:
            executor.add_node(node)
            executor.spin()
        return 0
    except ParameterError as err:
        print(f'[fatal] {err}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
