"""
``identity_fusion``: LiDAR tracks + iBeacon sightings -> identified tracks.

Subscribes ``tracks`` (one DiagnosticArray per revolution), ``ble/sightings`` and ``odom``
(odom -> velodyne: moves the receiver antenna, whose position on the machine in the sensor
frame is a parameter). For every tracks message it calls
:meth:`IdentityFusion.update` once and publishes ``identified_tracks``: the same statuses,
same header, with IDENTITY_KEYS appended, plus one ``beacon/<uuid>/<major>/<minor>`` status
per fused worker (his first beacon: all the tags he carries feed one identity) that carries
no track (keys worker_id, worker_name, distance_m, identity), and text labels on
``identity/markers``.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections import deque
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from ros_cw_safety import contract
from ros_cw_safety.ble.registry import WorkerRegistry
from ros_cw_safety.config import meta, validate
from ros_cw_safety.fusion.identity import FusionConfig, FusionResult, IdentityFusion, TrackObs
from ros_cw_safety.ros.diagnostics import (
    ERROR,
    OK,
    WARN,
    HealthReporter,
    key_values,
    make_status,
    values_dict,
)
from ros_cw_safety.ros.node_main import log_effective_config, main_for
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.qos import RELIABLE_QOS
from ros_cw_safety.ros.stamps import stamp_to_ns
from ros_cw_safety.rosenv import config_dir
from visualization_msgs.msg import Marker, MarkerArray


@dataclass(frozen=True)
class IdentityFusionNodeConfig:
    """Parameters of the identity_fusion node."""

    workers_file: str = field(default='', metadata=meta(
        'Worker registry YAML; empty: workers.yaml in the config folder.'))
    antenna_x_m: float = field(default=0.0, metadata=meta(
        'BLE receiver antenna position in the sensor frame (velodyne), x.', min=-50.0, max=50.0))
    antenna_y_m: float = field(default=0.0, metadata=meta(
        'BLE receiver antenna position in the sensor frame (velodyne), y.', min=-50.0, max=50.0))
    odom_max_age_s: float = field(default=1.0, metadata=meta(
        'Odometry further than this from a revolution\'s stamp is not used (WARN).', min=0.05))
    tracks_timeout_s: float = field(default=1.0, metadata=meta(
        'No tracks message for this long: ERROR on /diagnostics.', min=0.1))
    marker_height_m: float = field(default=1.2, metadata=meta(
        'Labels float this far above the track centroid.', min=0.0, max=10.0))
    fusion: FusionConfig = field(default_factory=FusionConfig)

    def __post_init__(self) -> None:
        validate(self)




_COLOURS = {
    contract.IDENTITY_MATCHED: (0.1, 0.9, 0.2),
    contract.IDENTITY_AMBIGUOUS: (1.0, 0.8, 0.0),
    contract.IDENTITY_NO_CANDIDATE: (1.0, 0.3, 0.2),
    contract.IDENTITY_STALE: (0.6, 0.6, 0.6),
}


class IdentityFusionNode(Node):
    """Tracks x sightings -> identities."""

    def __init__(self, **kwargs) -> None:  # noqa: ANN003 - forwarded to Node
        super().__init__('identity_fusion', **kwargs)
        self.cfg: IdentityFusionNodeConfig = declare_config(self, IdentityFusionNodeConfig)
        log_effective_config(self, self.cfg)
        path = self.cfg.workers_file or str(config_dir() / 'workers.yaml')
        self.registry = WorkerRegistry.load(path)
        self.fusion = IdentityFusion(self.cfg.fusion, self.registry)
        self._odom: deque[tuple[int, float, float, float]] = deque(maxlen=400)  # t, x, y, yaw
        self.counters = {'tracks_msgs': 0, 'sightings': 0, 'bad_statuses': 0, 'no_odom': 0}
        self._last_tracks_rx: int | None = None
        self._last_sighting_rx: int | None = None
        self._last_result: FusionResult | None = None
        self.pub = self.create_publisher(DiagnosticArray, contract.TOPIC_IDENTIFIED, RELIABLE_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, contract.TOPIC_IDENTITY_MARKERS,
                                                 RELIABLE_QOS)
        self.create_subscription(DiagnosticArray, contract.TOPIC_SIGHTINGS, self._on_sightings,
                                 RELIABLE_QOS)
        self.create_subscription(DiagnosticArray, contract.TOPIC_TRACKS, self._on_tracks,
                                 RELIABLE_QOS)
        self.create_subscription(Odometry, contract.TOPIC_ODOM, self._on_odom, RELIABLE_QOS)
        self.health = HealthReporter(self, 'identity_fusion')
        self.health.on_publish(self._health)

    # --- callbacks ------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        t = stamp_to_ns(msg.header.stamp)
        if self._odom and t < self._odom[-1][0]:
            self._odom.clear()  # time jumped back (bag loop): start over
        self._odom.append((t, p.x, p.y, yaw))

    def _on_sightings(self, msg: DiagnosticArray) -> None:
        self._last_sighting_rx = self.get_clock().now().nanoseconds
        for st in msg.status:
            kv = values_dict(st)
            try:
                beacon = contract.beacon_key(kv['uuid'], int(kv['major']), int(kv['minor']))
                stamp = int(kv.get('stamp_ns') or stamp_to_ns(msg.header.stamp))
                self.fusion.add_sighting(beacon, stamp, float(kv['rssi_dbm']),
                                         float(kv['tx_power_dbm']), float(kv['distance_m']))
                self.counters['sightings'] += 1
            except (KeyError, ValueError):
                self.counters['bad_statuses'] += 1

    def antenna_at(self, stamp_ns: int) -> tuple[float, float]:
        """Antenna position in odom at ``stamp_ns`` (nearest odometry; identity without)."""
        ax, ay = self.cfg.antenna_x_m, self.cfg.antenna_y_m
        if not self._odom:
            self.counters['no_odom'] += 1
            return ax, ay
        times = [o[0] for o in self._odom]
        i = bisect_left(times, stamp_ns)
        cands = [c for c in (i - 1, i) if 0 <= c < len(times)]
        j = min(cands, key=lambda c: abs(times[c] - stamp_ns))
        t, x, y, yaw = self._odom[j]
        if abs(t - stamp_ns) * 1e-9 > self.cfg.odom_max_age_s:
            self.counters['no_odom'] += 1
        c, s = math.cos(yaw), math.sin(yaw)
        return x + c * ax - s * ay, y + s * ax + c * ay

    def _on_tracks(self, msg: DiagnosticArray) -> None:
        self._last_tracks_rx = self.get_clock().now().nanoseconds
        self.counters['tracks_msgs'] += 1
        stamp = stamp_to_ns(msg.header.stamp)
        obs, pos = [], {}
        for st in msg.status:
            kv = values_dict(st)
            try:
                tid = int(kv['id'])
                x, y, z = float(kv['x_m']), float(kv['y_m']), float(kv.get('z_m', 0.0))
            except (KeyError, ValueError):
                self.counters['bad_statuses'] += 1
                continue
            if not (math.isfinite(x) and math.isfinite(y)):
                self.counters['bad_statuses'] += 1
                continue
            obs.append(TrackObs(tid, x, y, kv.get('class', 'unknown')))
            pos[tid] = (x, y, z)
        res = self.fusion.update(obs, stamp, self.antenna_at(stamp))
        self._last_result = res
        out = DiagnosticArray()
        out.header = msg.header
        for st in msg.status:
            try:
                ident = res.tracks.get(int(values_dict(st)['id']))
            except (KeyError, ValueError):
                ident = None
            if ident is None:
                continue
            st.values.extend(key_values(ident.values()))
            out.status.append(st)
        for b in res.beacons:
            w = b.worker
            out.status.append(make_status(
                f'beacon/{b.beacon}', WARN, w.name if w else 'unknown beacon',
                {'worker_id': w.worker_id if w else '', 'worker_name': w.name if w else '',
                 'distance_m': b.distance_m, 'identity': b.status, 'beacon': b.beacon,
                 'last_sighting_ns': b.last_sighting_ns}))
        self.pub.publish(out)
        self.pub_markers.publish(self._markers(msg, res, pos))

    def _markers(self, msg: DiagnosticArray, res: FusionResult,
                 pos: dict[int, tuple[float, float, float]]) -> MarkerArray:
        arr = MarkerArray()
        clear = Marker()
        clear.header.frame_id = contract.FRAME_ODOM
        clear.header.stamp = msg.header.stamp
        clear.ns = 'identity'
        clear.action = Marker.DELETEALL
        arr.markers.append(clear)
        for tid, ident in res.tracks.items():
            if tid not in pos:
                continue
            m = Marker()
            m.header.frame_id = contract.FRAME_ODOM
            m.header.stamp = msg.header.stamp
            m.ns, m.id = 'identity', tid
            m.type, m.action = Marker.TEXT_VIEW_FACING, Marker.ADD
            x, y, z = pos[tid]
            m.pose.position.x, m.pose.position.y = x, y
            m.pose.position.z = z + self.cfg.marker_height_m
            m.pose.orientation.w = 1.0
            m.scale.z = 0.5
            r, g, b = _COLOURS[ident.status]
            m.color.r, m.color.g, m.color.b, m.color.a = r, g, b, 1.0
            if ident.status == contract.IDENTITY_MATCHED and ident.worker is not None:
                m.text = f'{ident.worker.name} ({ident.confidence:.2f})'
            else:
                m.text = {contract.IDENTITY_AMBIGUOUS: 'person ?',
                          contract.IDENTITY_STALE: 'person (no BLE)'}.get(
                              ident.status, 'person (untagged)')
            arr.markers.append(m)
        return arr

    def _health(self) -> tuple[int, str, dict]:
        now = self.get_clock().now().nanoseconds
        tr_age = (now - self._last_tracks_rx) * 1e-9 if self._last_tracks_rx else -1.0
        s_age = (now - self._last_sighting_rx) * 1e-9 if self._last_sighting_rx else -1.0
        res = self._last_result
        counts = {k: 0 for k in (contract.IDENTITY_MATCHED, contract.IDENTITY_AMBIGUOUS,
                                 contract.IDENTITY_NO_CANDIDATE, contract.IDENTITY_STALE)}
        if res is not None:
            for ident in res.tracks.values():
                counts[ident.status] += 1
        values = {'tracks_age_s': tr_age, 'sightings_age_s': s_age,
                  **{f'{k.lower()}_tracks': v for k, v in counts.items()},
                  'beacons_without_track': len(res.beacons) if res else 0,
                  **self.counters, **{f'fusion_{k}': v for k, v in self.fusion.counters.items()}}
        if tr_age < 0 or tr_age > self.cfg.tracks_timeout_s:
            return ERROR, 'no tracks: identities not published', values
        stale_s = self.cfg.fusion.sightings_stale_s
        if s_age < 0 or s_age > stale_s:
            return WARN, 'no BLE sightings: identities STALE', values
        return OK, f'{counts[contract.IDENTITY_MATCHED]} track(s) identified', values


main = main_for(IdentityFusionNode)

if __name__ == '__main__':
    main()
