"""
Tracker node: extraction candidates + odometry (matched by stamp) -> tracks in odom.

Candidates wait up to ``odom_wait_s`` for the odometry of their revolution (the two arrive in
either order); then they are tracked with the exact or interpolated pose, or, when odometry is
missing or stale, with the configured fallback and a degraded (WARN/ERROR) /diagnostics status.
A ``tracks`` array is published for every revolution, empty or not, stamped with it.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point
from nav_msgs.msg import Odometry
from rclpy.node import Node
from ros_cw_safety.config import meta, validate
from ros_cw_safety.contract import (
    CANDIDATE_DTYPE,
    FRAME_ODOM,
    TOPIC_CANDIDATES,
    TOPIC_ODOM,
    TOPIC_TRACK_MARKERS,
    TOPIC_TRACKS,
)
from ros_cw_safety.ros.diagnostics import ERROR, OK, WARN, HealthReporter, make_status
from ros_cw_safety.ros.node_main import log_effective_config, main_for
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.pointcloud2 import PointCloudFormatError, from_msg
from ros_cw_safety.ros.poses import odom_pose
from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS
from ros_cw_safety.ros.stamps import ns_to_stamp, stamp_to_ns
from ros_cw_safety.tracking import LateCandidatesError, PoseBuffer, Track, Tracker, TrackerConfig
from ros_cw_safety.tracking.poses import LOOKUP_EXACT, LOOKUP_INTERPOLATED, LOOKUP_PENDING
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import Marker, MarkerArray

FALLBACK_LAST_POSE = 'last_pose'
FALLBACK_IDENTITY = 'identity'
FALLBACK_DROP = 'drop'
_COLOURS = {
    'worker': (1.0, 0.6, 0.0), 'bucket': (0.9, 0.1, 0.1), 'vehicle': (0.2, 0.4, 1.0),
    'static': (0.5, 0.5, 0.5), 'other': (0.7, 0.2, 0.9), 'unknown': (0.8, 0.8, 0.8),
}


@dataclass(frozen=True)
class TrackerNodeConfig:
    """The tracker node's parameters (``tracker.*`` is the core tracker's config)."""

    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    odom_wait_s: float = field(default=0.3, metadata=meta(
        'How long candidates wait for the odometry of their revolution, s.', min=0.0))
    odom_tolerance_s: float = field(default=0.005, metadata=meta(
        'Stamp difference still counted as the same revolution, s.', min=0.0))
    odom_fallback: str = field(default=FALLBACK_LAST_POSE, metadata=meta(
        'Without odometry for a revolution: last_pose (track with the newest pose, degraded), '
        'identity (sensor frame = odom: a fixed scanner), drop (skip the revolution).',
        choices=(FALLBACK_LAST_POSE, FALLBACK_IDENTITY, FALLBACK_DROP)))
    stale_input_s: float = field(default=0.5, metadata=meta(
        'No candidates (or no odometry) for this long is a fault on /diagnostics, s.', min=0.05))
    markers: bool = field(default=True, metadata=meta('Publish the tracks MarkerArray.'))

    def __post_init__(self) -> None:
        validate(self)




def tracks_msg(tracks: list[Track], stamp_ns: int) -> DiagnosticArray:
    """The contract's tracks DiagnosticArray (one status 'track/<id>' per track)."""
    arr = DiagnosticArray()
    arr.header.stamp = ns_to_stamp(stamp_ns)
    arr.header.frame_id = FRAME_ODOM
    arr.status = [make_status(f'track/{t.id}', OK, t.object_class, t.values(), 'tracker')
                  for t in tracks]
    return arr


def _marker(kind: int, ns: str, t: Track, sec: int, nsec: int, rgba: tuple) -> Marker:
    m = Marker()
    m.header.frame_id = FRAME_ODOM
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
    m.ns, m.id, m.type, m.action = ns, t.id, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    return m


def markers_msg(tracks: list[Track], stamp_ns: int) -> MarkerArray:
    """Cylinders, id/status text, velocity arrows and trails of the tracks."""
    out = MarkerArray()
    clear = Marker()
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    for t in tracks:
        r, g, b = _COLOURS.get(t.object_class, (0.8, 0.8, 0.8))
        rgba = (r, g, b, 0.35 if t.occluded else 0.8)

        def marker(kind: int, ns: str, t: Track = t, rgba: tuple = rgba) -> Marker:
            return _marker(kind, ns, t, sec, nsec, rgba)

        body = marker(Marker.CYLINDER, 'body')
        body.pose.position.x, body.pose.position.y, body.pose.position.z = t.x, t.y, t.z
        body.scale.x = body.scale.y = max(t.size_x, t.size_y, 0.2)
        body.scale.z = max(t.size_z, 0.2)
        text = marker(Marker.TEXT_VIEW_FACING, 'label')
        text.pose.position.x, text.pose.position.y = t.x, t.y
        text.pose.position.z = t.z + 0.5 * body.scale.z + 0.4
        text.scale.z = 0.4
        text.color.r = text.color.g = text.color.b = text.color.a = 1.0
        text.text = f'{t.id} {t.object_class} {t.status}' + (' (occluded)' if t.occluded else '')
        arrow = marker(Marker.ARROW, 'velocity')
        arrow.points = [Point(x=t.x, y=t.y, z=t.z), Point(x=t.x + t.vx, y=t.y + t.vy, z=t.z)]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.08, 0.16, 0.2
        out.markers += [body, text, arrow]
        if len(t.trail) > 1:
            trail = marker(Marker.LINE_STRIP, 'trail')
            trail.scale.x = 0.05
            trail.points = [Point(x=x, y=y, z=0.05) for x, y in t.trail]
            out.markers.append(trail)
    return out


class TrackerNode(Node):
    """extraction/candidates + odom -> tracks, tracks/markers."""

    def __init__(self, **kwargs) -> None:
        super().__init__('tracker', **kwargs)
        self.cfg: TrackerNodeConfig = declare_config(self, TrackerNodeConfig)
        log_effective_config(self, self.cfg)
        self._tracker = Tracker(self.cfg.tracker)
        # Poses and sensor-frame twists (the scan-time compensation of candidates) by stamp.
        self._poses = PoseBuffer(capacity=200, tolerance_ns=round(self.cfg.odom_tolerance_s * 1e9))
        self._pending: deque = deque(maxlen=50)
        self._pub = self.create_publisher(DiagnosticArray, TOPIC_TRACKS, RELIABLE_QOS)
        self._markers = self.create_publisher(MarkerArray, TOPIC_TRACK_MARKERS, RELIABLE_QOS)
        self.create_subscription(PointCloud2, TOPIC_CANDIDATES, self._on_candidates, SENSOR_QOS)
        self.create_subscription(Odometry, TOPIC_ODOM, self._on_odom, RELIABLE_QOS)
        self.create_timer(0.02, self._drain)
        self._counts = {'revolutions': 0, 'malformed': 0, 'odom_exact': 0,
                        'odom_interpolated': 0, 'odom_fallback': 0, 'dropped_no_odom': 0,
                        'odom_restarts': 0, 'late_dropped': 0, 'proc_ms': 0.0}
        self._last_candidates = None
        self._last_odom = None
        self._degraded_until = 0.0
        self._health = HealthReporter(self, 'tracker')
        self._health.on_publish(self._health_update)

    def _on_odom(self, msg: Odometry) -> None:
        pose = odom_pose(msg)
        if pose is None:  # NaN/inf or a zero quaternion
            self._counts['malformed'] += 1
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        tw = msg.twist.twist
        twist = np.array([tw.linear.x, tw.linear.y, tw.linear.z,
                          tw.angular.x, tw.angular.y, tw.angular.z])
        if not self._poses.add(stamp_ns, pose, twist):
            self._counts['odom_restarts'] += 1
        self._last_odom = time.monotonic()
        self._drain()

    def _on_candidates(self, msg: PointCloud2) -> None:
        try:
            table = from_msg(msg)
            if table.dtype.names != CANDIDATE_DTYPE.names:
                raise PointCloudFormatError(f'fields {table.dtype.names} are not candidates')
            table = table.astype(CANDIDATE_DTYPE)
        except (PointCloudFormatError, ValueError, TypeError) as err:
            self._counts['malformed'] += 1
            self.get_logger().warn(f'malformed candidates dropped: {err}',
                                   throttle_duration_sec=5.0)
            return
        self._last_candidates = time.monotonic()
        self._pending.append((stamp_to_ns(msg.header.stamp), table, time.monotonic()))
        self._drain()

    def _drain(self) -> None:
        while self._pending:
            stamp_ns, table, arrived = self._pending[0]
            kind, pose = self._poses.lookup(stamp_ns)
            if kind == LOOKUP_PENDING and time.monotonic() - arrived < self.cfg.odom_wait_s:
                return  # wait for the odometry of this revolution
            self._pending.popleft()
            if kind in (LOOKUP_EXACT, LOOKUP_INTERPOLATED):
                self._counts['odom_exact' if kind == LOOKUP_EXACT else 'odom_interpolated'] += 1
            else:
                self._degraded_until = time.monotonic() + 2.0
                fb = self.cfg.odom_fallback
                if fb == FALLBACK_DROP or (fb == FALLBACK_LAST_POSE and self._poses.newest()
                                           is None):
                    self._counts['dropped_no_odom'] += 1
                    continue
                self._counts['odom_fallback'] += 1
                pose = np.eye(4) if fb == FALLBACK_IDENTITY else self._poses.newest()
                self._track(table, stamp_ns, pose, with_twist=fb != FALLBACK_IDENTITY)
                continue
            self._track(table, stamp_ns, pose)

    def _track(self, table: np.ndarray, stamp_ns: int, pose: np.ndarray,
               with_twist: bool = True) -> None:
        t0 = time.perf_counter()
        twist = self._poses.twist_at(stamp_ns) if with_twist else None
        try:
            tracks = self._tracker.update(table, stamp_ns, pose, twist)
        except LateCandidatesError as err:
            self._counts['late_dropped'] += 1
            self.get_logger().warn(f'late candidates dropped: {err}', throttle_duration_sec=5.0)
            return
        self._counts['proc_ms'] = (time.perf_counter() - t0) * 1e3
        self._counts['revolutions'] += 1
        self._pub.publish(tracks_msg(tracks, stamp_ns))
        if self.cfg.markers:
            self._markers.publish(markers_msg(tracks, stamp_ns))

    def _health_update(self):
        now = time.monotonic()
        c = self._tracker.counters
        values = dict(self._counts)
        values.update(tracks=len(self._tracker.tracks()), live_tracks=self._tracker.n_tracks,
                      nan_dropped=c.nan_dropped, resets_backwards=c.resets_backwards,
                      spikes_rejected=c.spikes_rejected, tracks_born=c.tracks_born,
                      tracks_deleted=c.tracks_deleted, reidentified=c.reidentified,
                      reid_undone=c.reid_undone, coasts_stopped=c.coasts_stopped,
                      pending=len(self._pending))
        stale = self.cfg.stale_input_s
        if self._last_candidates is None or now - self._last_candidates > stale:
            return ERROR, f'no candidates for {stale} s', values
        if self._last_odom is None or now - self._last_odom > stale:
            return ERROR, f'odometry stale (> {stale} s): degraded, {self.cfg.odom_fallback}', \
                values
        if now < self._degraded_until:
            return WARN, 'degraded: revolutions without matching odometry', values
        return OK, 'ok', values


main = main_for(TrackerNode)

if __name__ == '__main__':
    main()
