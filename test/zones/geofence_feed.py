"""Test helper: publishes the geofence's inputs (odom, points, tracks, identities) at 10 Hz."""

from __future__ import annotations

import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from ros_cw_safety import contract as c
from ros_cw_safety.points import empty_points
from ros_cw_safety.ros.diagnostics import make_status
from ros_cw_safety.ros.pointcloud2 import to_msg
from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header


def _stamp(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


class Feed:
    """The upstream graph, faked: a fixed machine, one bucket, workers at settable positions."""

    def __init__(self, probe, period_s: float = 0.1) -> None:
        self.probe = probe
        self.period_s = period_s
        self.workers: dict[int, tuple[float, float]] = {}
        self.names: dict[int, str] = {}
        self.bucket = (5.0, 0.0)
        self.bucket_velocity = (0.5, 0.0)  # a moving bucket: the machine is operated
        self.send = {'points': True, 'odom': True, 'tracks': True, 'identified': False}
        self.changed_at: dict[int, float] = {}  # track id -> monotonic time of the last move
        self.stamp_offset_ns = 0  # < 0: the stamps of a replay that restarted
        self._lock = threading.Lock()
        self.pubs = {
            'odom': probe.publisher(c.TOPIC_ODOM, Odometry, RELIABLE_QOS),
            'points': probe.publisher(c.TOPIC_POINTS, PointCloud2, SENSOR_QOS),
            'tracks': probe.publisher(c.TOPIC_TRACKS, DiagnosticArray, RELIABLE_QOS),
            'identified': probe.publisher(c.TOPIC_IDENTIFIED, DiagnosticArray, RELIABLE_QOS),
        }
        self._cloud = empty_points(500)
        self._cloud['x'] = np.linspace(-10, 10, 500)
        self._cloud['z'] = -2.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> Feed:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def move(self, track_id: int, x: float, y: float) -> None:
        """Place a worker; the next revolution carries it (and is published at once)."""
        with self._lock:
            self.workers[track_id] = (x, y)
            self.changed_at[track_id] = time.monotonic()
        self.publish_revolution()

    def _tracks(self, stamp_ns: int, identified: bool) -> DiagnosticArray:
        arr = DiagnosticArray()
        arr.header.stamp = _stamp(stamp_ns)
        arr.header.frame_id = c.FRAME_ODOM
        rows = [(99, 'bucket', *self.bucket)] + [(i, 'worker', x, y)
                                                  for i, (x, y) in sorted(self.workers.items())]
        for tid, cls, x, y in rows:
            vx, vy = self.bucket_velocity if cls == 'bucket' else (0.0, 0.0)
            v = {'id': tid, 'class': cls, 'x_m': x, 'y_m': y, 'z_m': -1.0, 'vx_mps': vx,
                 'vy_mps': vy, 'size_x_m': 0.5, 'size_y_m': 0.5, 'size_z_m': 1.7,
                 'height_m': 1.7, 'status': 'stopping', 'occluded': False, 'confirmed': True,
                 'age_s': 5.0, 'last_seen_ns': stamp_ns, 'pos_std_m': 0.05}
            if identified:
                name = self.names.get(tid, '')
                v.update({'identity': c.IDENTITY_MATCHED if name else c.IDENTITY_NO_CANDIDATE,
                          'identity_confidence': 0.9 if name else 0.0,
                          'worker_id': f'w{tid}' if name else '', 'worker_name': name,
                          'role': '', 'beacon': ''})
            arr.status.append(make_status(f'track/{tid}', 0, cls, v))
        return arr

    def publish_revolution(self) -> None:
        with self._lock:
            now = time.time_ns() + self.stamp_offset_ns
            header = Header(stamp=_stamp(now), frame_id=c.FRAME_SENSOR)
            if self.send['points']:
                self.pubs['points'].publish(to_msg(self._cloud, header))
            if self.send['odom']:
                odom = Odometry()
                odom.header.stamp = _stamp(now)
                odom.header.frame_id = c.FRAME_ODOM
                odom.child_frame_id = c.FRAME_SENSOR
                odom.pose.pose.orientation.w = 1.0
                self.pubs['odom'].publish(odom)
            if self.send['tracks']:
                self.pubs['tracks'].publish(self._tracks(now, identified=False))
            if self.send['identified']:
                self.pubs['identified'].publish(self._tracks(now, identified=True))

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            self.publish_revolution()
