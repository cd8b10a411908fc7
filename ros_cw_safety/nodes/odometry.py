"""
Odometry node: KISS-ICP on every revolution of ``velodyne_points`` -> nav_msgs/Odometry.

Registration runs on a worker thread (it takes milliseconds; callbacks never block): the
subscription hands the newest revolution over a one-slot queue, a revolution that arrives
while one is waiting replaces it and is counted as dropped.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from ros_cw_safety.config import meta, validate
from ros_cw_safety.contract import (
    FRAME_ODOM,
    FRAME_SENSOR,
    TOPIC_ODOM,
    TOPIC_POINTS,
    TOPIC_TRACKS,
)
from ros_cw_safety.odometry import STATUS_OK, LidarOdometry, OdometryConfig, OdometryResult
from ros_cw_safety.points import POINT_DTYPE
from ros_cw_safety.ros.diagnostics import ERROR, OK, WARN, HealthReporter, values_dict
from ros_cw_safety.ros.node_main import log_effective_config, main_for
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.pointcloud2 import PointCloudFormatError, from_msg
from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS
from ros_cw_safety.ros.stamps import ns_to_stamp, stamp_to_ns
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import PointCloud2


@dataclass(frozen=True)
class OdometryNodeConfig:
    """The odometry node's parameters (``odometry.*`` is the KISS-ICP wrapper's config)."""

    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    mover_classes: tuple[str, ...] = field(default=('worker', 'bucket', 'vehicle'), metadata=meta(
        'Track classes excluded from registration when odometry.exclude_movers is set.'))
    stale_input_s: float = field(default=0.5, metadata=meta(
        'No revolution for this long is an ERROR on /diagnostics, s.', min=0.05))

    def __post_init__(self) -> None:
        validate(self)


def odometry_msg(result: OdometryResult) -> Odometry:
    """nav_msgs/Odometry of one registration (stamp = the revolution's)."""
    msg = Odometry()
    msg.header.stamp = ns_to_stamp(result.stamp_ns)
    msg.header.frame_id = FRAME_ODOM
    msg.child_frame_id = FRAME_SENSOR
    p = result.pose
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = \
        (float(v) for v in p[:3, 3])
    q = Rotation.from_matrix(p[:3, :3]).as_quat()  # x, y, z, w
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    msg.pose.covariance = [float(v) for v in result.covariance.reshape(-1)]
    tw = msg.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in result.linear_velocity)
    tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in result.angular_velocity)
    msg.twist.covariance = [float(v) * 100.0 for v in result.covariance.reshape(-1)]
    return msg


class OdometryNode(Node):
    """velodyne_points -> odom (KISS-ICP)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('odometry', **kwargs)
        self.cfg: OdometryNodeConfig = declare_config(self, OdometryNodeConfig)
        log_effective_config(self, self.cfg)
        self._odometry = LidarOdometry(self.cfg.odometry)
        self._pub = self.create_publisher(Odometry, TOPIC_ODOM, RELIABLE_QOS)
        self.create_subscription(PointCloud2, TOPIC_POINTS, self._on_points, SENSOR_QOS)
        self._movers = np.zeros((0, 3))
        self._movers_lock = threading.Lock()
        if self.cfg.odometry.exclude_movers:
            self.create_subscription(DiagnosticArray, TOPIC_TRACKS, self._on_tracks, RELIABLE_QOS)
        self._queue: queue.Queue = queue.Queue(maxsize=1)
        self._stop = threading.Event()
        self._counts = {'revolutions': 0, 'dropped': 0, 'malformed': 0, 'errors': 0}
        self._last: OdometryResult | None = None
        self._last_rx = None
        self._rx_times: list[float] = []
        self._health = HealthReporter(self, 'odometry')
        self._health.on_publish(self._health_update)
        self._worker = threading.Thread(target=self._run, name='odometry', daemon=True)
        self._worker.start()

    def _on_points(self, msg: PointCloud2) -> None:
        try:
            pts = from_msg(msg)
            missing = {'x', 'y', 'z', 'time'} - set(pts.dtype.names)
            if missing:
                raise PointCloudFormatError(f'missing fields {sorted(missing)}')
        except PointCloudFormatError as err:
            self._counts['malformed'] += 1
            self.get_logger().warn(f'malformed cloud dropped: {err}', throttle_duration_sec=5.0)
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now = time.monotonic()
        self._last_rx = now
        self._rx_times = [t for t in self._rx_times if now - t < 2.0] + [now]
        item = (np.array(pts[['x', 'y', 'z', 'time']]) if pts.dtype != POINT_DTYPE
                else np.array(pts), stamp_ns)
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            try:
                self._queue.get_nowait()
                self._counts['dropped'] += 1
            except queue.Empty:
                pass
            self._queue.put_nowait(item)

    def _on_tracks(self, msg: DiagnosticArray) -> None:
        rows = []
        for st in msg.status:
            v = values_dict(st)
            if v.get('class') not in self.cfg.mover_classes:
                continue
            try:
                radius = 0.5 * math.hypot(float(v['size_x_m']), float(v['size_y_m']))
                rows.append((float(v['x_m']), float(v['y_m']),
                             radius + self.cfg.odometry.mover_margin_m))
            except (KeyError, ValueError):
                continue
        with self._movers_lock:
            self._movers = np.array(rows, dtype=float).reshape(-1, 3)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                pts, stamp_ns = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            with self._movers_lock:
                movers = self._movers
            try:
                result = self._odometry.register(pts, stamp_ns, movers)
            except Exception as err:  # noqa: BLE001 - keep the node alive, report it
                self._counts['errors'] += 1
                self.get_logger().error(f'registration error: {err}', throttle_duration_sec=5.0)
                continue
            self._counts['revolutions'] += 1
            self._last = result
            if result.status != STATUS_OK:
                self.get_logger().warn(f'odometry {result.status} at {stamp_ns}',
                                       throttle_duration_sec=2.0)
            self._pub.publish(odometry_msg(result))

    def _health_update(self):
        now = time.monotonic()
        r = self._last
        c = self._odometry.counters
        values = dict(self._counts)
        values.update(input_rate_hz=len([t for t in self._rx_times if now - t < 1.0]),
                      resets=c.resets, restarts=c.restarts, degenerate_revolutions=c.degenerate,
                      insufficient_revolutions=c.insufficient, invalid_points=c.invalid_points,
                      ground_unobserved=c.ground_unobserved)
        if self.cfg.odometry.fixed_mount:
            values.update(fixed_mount=True, mount_strikes=c.mount_strikes,
                          mount_moves=c.mount_moves)
        if r is not None:
            values.update(status=r.status, registration_ms=r.registration_ms,
                          points_in=r.n_points_in, points_used=r.n_points_used,
                          points_excluded=r.n_points_excluded, degenerate=r.degenerate,
                          weakest_constraint=r.weakest_constraint, threshold_m=r.threshold_m)
        if self._last_rx is None or now - self._last_rx > self.cfg.stale_input_s:
            return ERROR, f'no point cloud for {self.cfg.stale_input_s} s', values
        if r is not None and r.status != STATUS_OK:
            return WARN, f'odometry {r.status}', values
        if c.mount_moves:
            # Latched: the fixed scanner was knocked; odom followed it, but the mount (and the
            # zones drawn against the old view) want a look.
            return WARN, (f'fixed scanner moved {c.mount_moves} time(s), last by '
                          f'{c.last_mount_move_m:.2f} m / {c.last_mount_move_deg:.1f} deg: '
                          'check the mount'), values
        return OK, 'ok', values

    def close(self) -> None:
        """Stop the worker thread."""
        self._stop.set()
        self._worker.join(timeout=2.0)


main = main_for(OdometryNode)

if __name__ == '__main__':
    main()
