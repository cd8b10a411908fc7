"""
The 1 Hz health status every node publishes on /diagnostics, and KeyValue helpers.

A node keeps a :class:`HealthReporter` and updates it from its callbacks; the reporter's timer
publishes one DiagnosticStatus (name ``<node name>``, ``hardware_id``, level, message, values)
at 1 Hz. Nodes compute rates and input ages in an ``on_publish`` callback, so a stalled input
shows as an ERROR at the next report instead of the last OK being repeated.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from ros_cw_safety.ros.qos import DIAGNOSTICS_QOS

# Levels as ints (the message constants are one-byte ``bytes`` in Jazzy).
OK = 0
WARN = 1
ERROR = 2
STALE = 3

DIAGNOSTICS_TOPIC = '/diagnostics'


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def key_values(values: Mapping[str, Any]) -> list[KeyValue]:
    """KeyValue list of a mapping; floats in 6 significant digits, bools as true/false."""
    return [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]


def values_dict(status: DiagnosticStatus) -> dict[str, str]:
    """The KeyValue pairs of a status as a dict."""
    return {kv.key: kv.value for kv in status.values}


def make_status(
    name: str, level: int, message: str, values: Mapping[str, Any], hardware_id: str = ''
) -> DiagnosticStatus:
    """One DiagnosticStatus (level is one of OK, WARN, ERROR, STALE)."""
    return DiagnosticStatus(
        level=bytes([int(level)]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=key_values(values),
    )


def status_level(status: DiagnosticStatus) -> int:
    """Level of a DiagnosticStatus as an int (the field is a one-byte ``bytes``)."""
    lvl = status.level
    return lvl[0] if isinstance(lvl, (bytes, bytearray)) else int(lvl)


class HealthReporter:
    """Publishes a node's health on /diagnostics at a fixed rate."""

    def __init__(
        self,
        node: Node,
        hardware_id: str,
        *,
        period_s: float = 1.0,
        extra: Callable[[], Iterable[DiagnosticStatus]] | None = None,
    ) -> None:
        self._node = node
        self._hardware_id = hardware_id
        self._level = OK
        self._message = 'starting'
        self._values: dict[str, Any] = {}
        self._extra = extra
        self._update: Callable[[], tuple[int, str, Mapping[str, Any]]] | None = None
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._timer = node.create_timer(period_s, self.publish)

    def set(self, level: int, message: str, **values: Any) -> None:
        """Set the level, message and (merged) values of the next report."""
        self._level, self._message = level, message
        self._values.update(values)

    def on_publish(self, update: Callable[[], tuple[int, str, Mapping[str, Any]]]) -> None:
        """Compute level, message and values at each report (rates, ages) with ``update``."""
        self._update = update

    def publish(self) -> None:
        """Publish the current health now (also called by the timer)."""
        if self._update is not None:
            level, message, values = self._update()
            self.set(level, message, **values)
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        arr.status.append(
            make_status(
                self._node.get_fully_qualified_name().lstrip('/') or self._node.get_name(),
                self._level,
                self._message,
                self._values,
                self._hardware_id,
            )
        )
        if self._extra is not None:
            arr.status.extend(self._extra())
        self._pub.publish(arr)
