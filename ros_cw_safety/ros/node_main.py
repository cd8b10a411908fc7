"""
The one ``main`` shape of every node (ros2/examples, Jazzy).

``run_node(MyNode)`` initialises rclpy, builds the node (a ConfigError at start-up becomes one
clear error line and exit code 2), spins a SingleThreadedExecutor (MultiThreadedExecutor stalls
in this rclpy: ros2/rclpy#1223, #1452) and always shuts down cleanly on SIGINT/SIGTERM.
"""

from __future__ import annotations

import signal
import sys
from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from ros_cw_safety.config import as_dict
from ros_cw_safety.errors import EXIT_CONFIG_ERROR, ConfigError


def log_effective_config(node: Node, cfg: object) -> None:
    """Log a node's effective config once at start-up."""
    node.get_logger().info(f'effective config: {as_dict(cfg)}')


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def refuse_unknown_parameters(node: Node) -> None:
    """
    A ConfigError naming each parameter given to the node (params file, ``-p``) it never declared.

    rclpy ignores such a value silently, so a misspelt or misplaced parameter (``tracker.x``
    for ``tracker.tracker.x``) would leave the default in force without a word.
    """
    given = getattr(node, '_parameter_overrides', None) or {}
    unknown = sorted(n for n in given
                     if not node.has_parameter(n) and not n.startswith('qos_overrides.'))
    if unknown:
        raise ConfigError(f'unknown parameter(s) for node {node.get_name()!r}: '
                          f'{", ".join(unknown)} (docs/parameters.md lists the declared ones)')


def run_node(factory: Callable[..., Node], args: Sequence[str] | None = None) -> int:
    """Run one node until shutdown; returns the process exit code."""
    rclpy.init(args=args)
    # SIGTERM (the bring-up's stop) takes the same clean path as Ctrl-C.
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    try:
        try:
            node = factory()
            refuse_unknown_parameters(node)
        except ConfigError as err:
            print(f'[ERROR] invalid configuration: {err}', file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_for(factory: Callable[..., Node]) -> Callable[[], None]:
    """A console-script ``main`` for a node class."""

    def main(args: Sequence[str] | None = None) -> None:
        sys.exit(run_node(factory, args))

    return main
