"""
The eval recorder: an in-process rclpy node that records the graph's outputs with receive times.

Runs in a private :class:`rclpy.Context` with a SingleThreadedExecutor in its own thread, so the
runner's main thread stays free to supervise processes. Callbacks only convert and append
(no numeric work), and every message is stamped with ``time.time_ns()`` on arrival, the same host
clock the simulator's ground truth uses. QoS per the topic contract; an incompatible publisher
is noted in ``warnings`` (a silent mismatch would score as "nothing detected").
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from ros_cw_safety import contract as c
from ros_cw_safety.evaluation.scorecard import (
    T_ACTIVITIES,
    T_ALERTS,
    T_CANDIDATES,
    T_DIAGNOSTICS,
    T_IDENTIFIED,
    T_ODOM,
    T_TRACKS,
    Recording,
)

T_ZONES = c.TOPIC_ZONES
T_SIGHTINGS = c.TOPIC_SIGHTINGS
_CANDIDATE_FIELDS = ('id', 'object_class', 'moving', 'x', 'y', 'z', 'height_m', 'range_m',
                     'n_points')


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


class GraphRecorder:
    """Subscribes to every output topic of the graph and fills a :class:`Recording`."""

    def __init__(self, domain_id: int, recording: Recording | None = None) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile
        from ros_cw_safety.ros.diagnostics import status_level, values_dict
        from ros_cw_safety.ros.qos import DIAGNOSTICS_QOS, LATCHED_QOS, RELIABLE_QOS
        from sensor_msgs.msg import PointCloud2

        self._rclpy = rclpy
        self._values_dict, self._status_level = values_dict, status_level
        self.recording = recording or Recording()
        self.warnings: list[str] = []
        self.counts: dict[str, int] = {}
        self._lock = threading.Lock()
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=domain_id)
        self.node = rclpy.create_node('cw_safety_eval_recorder', context=self._context)
        # The contract's reliable profile, deeper: keep everything the recorder has not taken.
        reliable = QoSProfile(history=RELIABLE_QOS.history, depth=200,
                              reliability=RELIABLE_QOS.reliability,
                              durability=RELIABLE_QOS.durability)
        subs = [
            (PointCloud2, T_CANDIDATES, reliable, self._on_candidates),
            (DiagnosticArray, T_TRACKS, reliable, None),
            (DiagnosticArray, T_IDENTIFIED, reliable, None),
            (DiagnosticArray, T_ALERTS, reliable, None),
            (DiagnosticArray, T_ACTIVITIES, reliable, None),
            (DiagnosticArray, T_SIGHTINGS, reliable, None),
            (DiagnosticArray, T_ZONES, LATCHED_QOS, None),
            (DiagnosticArray, T_DIAGNOSTICS, DIAGNOSTICS_QOS, None),
            (Odometry, T_ODOM, reliable, self._on_odom),
        ]
        self._subs = []
        for msg_type, topic, qos, cb in subs:
            callback = cb if cb is not None else self._diag_cb(topic)
            events = SubscriptionEventCallbacks(
                incompatible_qos=lambda info, t=topic: self._warn(
                    f'{t}: a publisher has an incompatible QoS ({info.last_policy_kind})'))
            self._subs.append(self.node.create_subscription(
                msg_type, topic, callback, qos, event_callbacks=events))
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name='eval-recorder', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception:  # noqa: BLE001 - shutdown races end the spin; nothing to record
            pass

    def _warn(self, text: str) -> None:
        if text not in self.warnings:
            self.warnings.append(text)

    def _add(self, topic: str, stamp_ns: int, recv_ns: int, items: list[dict]) -> None:
        with self._lock:
            self.recording.add(topic, stamp_ns, recv_ns, items)
            self.counts[topic] = self.counts.get(topic, 0) + 1

    def _diag_cb(self, topic: str) -> Any:
        def cb(msg: Any) -> None:
            recv = time.time_ns()
            items = []
            for st in msg.status:
                d: dict[str, Any] = {'name': st.name, 'message': st.message,
                                     'diag_level': self._status_level(st),
                                     'hardware_id': st.hardware_id}
                d.update(self._values_dict(st))
                items.append(d)
            self._add(topic, _stamp_ns(msg.header), recv, items)
        return cb

    def _on_candidates(self, msg: Any) -> None:
        from ros_cw_safety.ros.pointcloud2 import from_msg

        recv = time.time_ns()
        try:
            arr = from_msg(msg)
        except Exception as err:  # noqa: BLE001 - a malformed table is noted, not fatal
            self._warn(f'{T_CANDIDATES}: unreadable table ({err})')
            return
        names = [f for f in _CANDIDATE_FIELDS if f in (arr.dtype.names or ())]
        items = [{f: row[f].item() for f in names} for row in arr]
        self._add(T_CANDIDATES, _stamp_ns(msg.header), recv, items)

    def _on_odom(self, msg: Any) -> None:
        recv = time.time_ns()
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        self._add(T_ODOM, _stamp_ns(msg.header), recv,
                  [{'x': p.x, 'y': p.y, 'z': p.z, 'yaw': yaw}])

    def publishers(self, topic: str) -> int:
        """Publishers of a topic seen by the recorder (discovery check)."""
        return self.node.count_publishers(topic)

    def diagnostics_from(self) -> set[str]:
        """Names of the statuses seen on /diagnostics so far (node names among them)."""
        with self._lock:
            return {d['name'] for m in self.recording.topic(T_DIAGNOSTICS) for d in m.items}

    def close(self) -> None:
        """Stop spinning and leave the domain."""
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self._context)
        self._thread.join(timeout=2.0)
