"""
The ``geofence`` node: every agent against every zone and the bucket, per revolution.

Inputs: identified_tracks (names) and tracks (the fallback: an untagged worker or a dead
identity node still alerts), odom (the machine pose), velodyne_points and the extraction's
labelled cloud (staleness, pit, doors), /diagnostics (the driver's ERROR = protection lost).
Outputs: alerts (10 Hz and at once on a change), activities (+ text markers), zones and
zones/markers (latched, whenever they change). Decisions live in ros_cw_safety.zones.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import shapely
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point as PointMsg
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from ros_cw_safety import contract as c
from ros_cw_safety.points import LABEL_GROUND, LABEL_NOISE
from ros_cw_safety.ros.diagnostics import (
    ERROR,
    OK,
    STALE,
    WARN,
    HealthReporter,
    make_status,
    status_level,
    values_dict,
)
from ros_cw_safety.ros.node_main import log_effective_config, main_for
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.pointcloud2 import PointCloudFormatError, from_msg
from ros_cw_safety.ros.poses import odom_pose
from ros_cw_safety.ros.qos import LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS
from ros_cw_safety.ros.stamps import stamp_to_ns
from ros_cw_safety.rosenv import config_dir
from ros_cw_safety.zones.alerts import (
    INPUT_IDENTITIES,
    INPUT_ODOM,
    INPUT_POINTS,
    INPUT_TRACKS,
    Bucket,
    GeofenceEngine,
    InputMonitor,
    Step,
    overall_level,
)
from ros_cw_safety.zones.cloud_folds import CloudFolds
from ros_cw_safety.zones.config import GeofenceConfig
from ros_cw_safety.zones.framework import (
    ACTIVITY_ENDED,
    ActivityClassifier,
    Agent,
    Modifier,
    Resource,
    door_state,
    vehicle_zones,
)
from ros_cw_safety.zones.geometry import machine_pose_from_sensor, yaw_from_quaternion
from ros_cw_safety.zones.site_file import load_site
from ros_cw_safety.zones.track_input import parse_tracks
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import Marker, MarkerArray

CATEGORY_RGBA = {  # fence colours by category (outdoor safe green ... underground dark)
    'outdoor': (0.2, 0.8, 0.3, 0.9),
    'semi_outdoor': (1.0, 0.45, 0.0, 1.0),
    'semi_underground': (0.6, 0.35, 0.15, 1.0),
    'underground': (0.35, 0.3, 0.6, 1.0),
}


def resolve_zones_file(name: str) -> Path:
    """A zones file path as given, else relative to the package config folder."""
    p = Path(name).expanduser()
    if p.is_absolute() or p.is_file():
        return p
    return config_dir() / p




class GeofenceNode(Node):
    """Thin ROS shell around :class:`GeofenceEngine`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('geofence', **kwargs)
        self.cfg: GeofenceConfig = declare_config(self, GeofenceConfig)
        log_effective_config(self, self.cfg)
        path = resolve_zones_file(self.cfg.zones_file)
        self.site = load_site(path)
        self.get_logger().info(f'zones: {self.site.describe()}')
        self.engine = GeofenceEngine(self.cfg, self.site)
        self.activities = ActivityClassifier(vehicle_zones=vehicle_zones(self.site))
        self.resources = [Resource.from_spec(r) for r in self.site.resources]
        self.door_states = {d.name: 'unknown' for d in self.site.doors}
        st = self.cfg.staleness
        needed = [INPUT_TRACKS]
        if st.require_points:
            needed.append(INPUT_POINTS)
        if st.require_odom:
            needed.append(INPUT_ODOM)
        self.inputs = InputMonitor({INPUT_POINTS: st.points_s, INPUT_ODOM: st.odom_s,
                                    INPUT_TRACKS: st.tracks_s, INPUT_IDENTITIES: st.identities_s},
                                   tuple(needed))
        self.log = None
        if self.cfg.transgression_log:
            from ros_cw_safety.zones.transgressions import TransgressionLog

            self.log = TransgressionLog(self.cfg.transgression_log)
            self.get_logger().info(f'transgression log: {self.log.path}')
        # Latest inputs.
        self._odom: tuple[int, np.ndarray, np.ndarray] | None = None  # stamp, t, R (velodyne)
        self._sensor_yaw = 0.0
        self._identities: dict[int, tuple[str, str, str]] = {}
        self._identities_stamp_ns = 0
        self._last_rev_ns = 0
        self._last_step: Step | None = None
        self._last_key: tuple | None = None
        self._last_pub_mono = 0.0
        self._zones_dirty = True
        self._zones_pub_mono = -math.inf
        self._folds = CloudFolds(bool(self.site.doors), self.engine.pit is not None,
                                 self.cfg.pit.update_period_s)
        self._machine_state = 'unknown'
        self._last_activity_keys: set[str] = set()
        # Health counters.
        self.revolutions = 0
        self.bad_messages = 0
        self.step_ms = 0.0
        self.published = 0
        self.resets_backwards = 0
        self._pub_alerts = self.create_publisher(DiagnosticArray, c.TOPIC_ALERTS, RELIABLE_QOS)
        self._pub_act = self.create_publisher(DiagnosticArray, c.TOPIC_ACTIVITIES, RELIABLE_QOS)
        self._pub_act_markers = self.create_publisher(MarkerArray, c.TOPIC_ACTIVITY_MARKERS,
                                                      RELIABLE_QOS)
        self._pub_zones = self.create_publisher(DiagnosticArray, c.TOPIC_ZONES, LATCHED_QOS)
        self._pub_zone_markers = self.create_publisher(MarkerArray, c.TOPIC_ZONE_MARKERS,
                                                       LATCHED_QOS)
        self.create_subscription(DiagnosticArray, c.TOPIC_TRACKS, self._on_tracks, RELIABLE_QOS)
        self.create_subscription(DiagnosticArray, c.TOPIC_IDENTIFIED, self._on_identified,
                                 RELIABLE_QOS)
        self.create_subscription(Odometry, c.TOPIC_ODOM, self._on_odom, RELIABLE_QOS)
        self.create_subscription(PointCloud2, c.TOPIC_POINTS, self._on_points, SENSOR_QOS,
                                 raw=True)
        self.create_subscription(PointCloud2, c.TOPIC_LABELLED, self._on_labelled, SENSOR_QOS,
                                 raw=True)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 RELIABLE_QOS)
        self.health = HealthReporter(self, 'geofence')
        self.health.on_publish(self._health)
        self.create_timer(1.0 / self.cfg.publish_rate_hz, self._on_rate_timer)
        self.create_timer(st.check_period_s, self._on_check_timer)
        self._publish_zones(force=True)

    # --- inputs ---------------------------------------------------------------------------
    @staticmethod
    def _mono_ns() -> int:
        # Staleness is about data still arriving, so it is judged on the steady clock (a
        # paused replay is a fault too); decisions use the revolution stamps.
        return time.monotonic_ns()

    def _on_odom(self, msg: Odometry) -> None:
        q = msg.pose.pose.orientation
        pose = odom_pose(msg)
        if pose is None:
            self.bad_messages += 1
            return
        self.inputs.seen(INPUT_ODOM, self._mono_ns())
        self._odom = (stamp_to_ns(msg.header.stamp), pose[:3, 3].copy(), pose[:3, :3])
        self._sensor_yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)

    def _on_points(self, raw: bytes) -> None:
        self.inputs.seen(INPUT_POINTS, self._mono_ns())
        self._fold_cloud(raw, labelled=False)

    def _on_labelled(self, raw: bytes) -> None:
        self.inputs.seen(INPUT_POINTS, self._mono_ns())
        self._fold_cloud(raw, labelled=True)

    def _fold_cloud(self, raw: bytes, labelled: bool) -> None:
        # One of the revolution's two clouds is folded (doors, pit), never both.
        plan = self._folds.on_cloud(labelled, time.monotonic())
        if not plan.fold:
            return
        try:
            cloud = from_msg(deserialize_message(raw, PointCloud2))
            xyz = np.stack([cloud['x'], cloud['y'], cloud['z']], axis=1).astype(np.float64)
            labels = cloud['label'] if labelled and 'label' in cloud.dtype.names else None
        except (PointCloudFormatError, ValueError, KeyError, TypeError):
            self.bad_messages += 1
            return
        if self._odom is not None:
            _, t, rot = self._odom
            xyz = xyz @ rot.T + t
        elif self.cfg.staleness.require_odom:
            return  # no pose yet: the cloud cannot be placed
        if labels is not None:
            keep = labels != LABEL_NOISE
            xyz, labels = xyz[keep], labels[keep]
        if plan.pit:
            self._folds.pit_folded(time.monotonic())
            ground = (labels == LABEL_GROUND) if labels is not None else None
            if self.engine.fold_cloud(xyz, ground):
                self._zones_dirty = True
        for door in self.site.doors:
            state = door_state(door, xyz)
            if state != self.door_states[door.name]:
                self.get_logger().info(f'door {door.name}: {state}')
                self.door_states[door.name] = state

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            name = st.name.lstrip('/')
            if not any(name == n or name.endswith('/' + n) for n in self.cfg.sensor_diagnostics):
                continue
            level = status_level(st)
            was = self.inputs.sensor_error
            self.inputs.set_sensor_error(f'{name}: {st.message}' if level in (ERROR, STALE)
                                         else '')
            if bool(was) != bool(self.inputs.sensor_error):
                self._publish_alerts_if_changed()

    def _parse(self, msg: DiagnosticArray) -> tuple[list[Agent], Bucket | None, dict]:
        parsed = parse_tracks(((st.name, st.message, values_dict(st)) for st in msg.status),
                              self.cfg.alert.agent_classes)
        self.bad_messages += parsed.bad
        return parsed.agents, parsed.bucket, parsed.identities

    def _on_identified(self, msg: DiagnosticArray) -> None:
        now = self._mono_ns()
        self.inputs.seen(INPUT_IDENTITIES, now)
        self.inputs.seen(INPUT_TRACKS, now)
        agents, bucket, idents = self._parse(msg)
        self._identities = idents
        self._identities_stamp_ns = stamp_to_ns(msg.header.stamp)
        self._revolution(stamp_to_ns(msg.header.stamp), agents, bucket, relabel_only=True)

    def _on_tracks(self, msg: DiagnosticArray) -> None:
        self.inputs.seen(INPUT_TRACKS, self._mono_ns())
        agents, bucket, _ = self._parse(msg)
        self._revolution(stamp_to_ns(msg.header.stamp), agents, bucket, relabel_only=False)

    # --- one revolution -------------------------------------------------------------------
    def _named(self, agents: list[Agent]) -> list[Agent]:
        fresh = self.inputs.age_s(INPUT_IDENTITIES, self._mono_ns()) <= \
            self.cfg.staleness.identities_s
        out = []
        for a in agents:
            wid, name, ident = self._identities.get(a.track_id, ('', '', ''))
            if not fresh:
                wid, name, ident = '', '', c.IDENTITY_STALE if ident else ''
            out.append(dataclasses.replace(
                a, worker_id=wid if ident == c.IDENTITY_MATCHED else '',
                worker_name=name if ident == c.IDENTITY_MATCHED else '', identity=ident))
        return out

    def _revolution(self, stamp_ns: int, agents: list[Agent], bucket: Bucket | None,
                    relabel_only: bool) -> None:
        if stamp_ns <= self._last_rev_ns:
            if (self._last_rev_ns - stamp_ns) * 1e-9 > self.cfg.max_backwards_s:
                self._restart_timeline(stamp_ns)
            else:
                # The other input already decided this revolution; the identified copy only
                # brings names.
                if relabel_only and self._last_step is not None:
                    self._publish_alerts_if_changed()
                return
        t0 = time.perf_counter()
        self._last_rev_ns = stamp_ns
        pose = pose_stamp = None
        if self._odom is not None:
            pose_stamp, t, _ = self._odom
            pose = machine_pose_from_sensor(float(t[0]), float(t[1]), self._sensor_yaw,
                                            self.cfg.machine)
        step = self.engine.step(stamp_ns, pose, self._named(agents), bucket, pose_stamp)
        self._last_step = step
        self._machine_state = step.machine_state
        self.revolutions += 1
        if step.zones_changed:
            self._zones_dirty = True
        for ev in step.events:
            self.get_logger().info(f'agent {ev.track_id} {ev.kind}: {ev.previous} -> '
                                   f'{ev.level} ({ev.zone or "outdoor"})')
        if self.log is not None and step.transgressions:
            self.log.write(step.transgressions)
        self._publish_activities(step)
        self.step_ms = (time.perf_counter() - t0) * 1e3
        self._publish_alerts_if_changed()
        self._publish_zones()

    def _restart_timeline(self, stamp_ns: int) -> None:
        # Time went back (a replay restarted or looped, the clock jumped): ignoring the new
        # timeline would leave the last decision standing while the inputs look fresh.
        self.get_logger().warning(
            f'tracks stamped {(self._last_rev_ns - stamp_ns) * 1e-9:.1f} s before the last '
            f'revolution: new timeline, geofence state restarted')
        self.engine = GeofenceEngine(self.cfg, self.site)
        back_ns = int(self.cfg.max_backwards_s * 1e9)
        if self._odom is not None and self._odom[0] - stamp_ns > back_ns:
            self._odom = None  # the old timeline's pose (the new one's may have come first)
        self._identities = {}  # names of the old timeline's track ids
        self._last_rev_ns = 0
        self.resets_backwards += 1

    # --- outputs --------------------------------------------------------------------------
    def _decision(self) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
        needed, other = self.inputs.faults(self._mono_ns())
        agent_level = self._last_step.level if self._last_step is not None else 'CLEAR'
        return overall_level(agent_level, needed), needed, other

    def _key(self) -> tuple:
        level, needed, other = self._decision()
        agents = ()
        if self._last_step is not None:
            agents = tuple((a.agent.track_id, a.level, a.zone, a.agent.worker_name)
                           for a in self._last_step.alerts)
        return level, needed, other, agents

    def _publish_alerts_if_changed(self) -> None:
        key = self._key()
        if key != self._last_key:
            self._publish_alerts(key)

    def _on_rate_timer(self) -> None:
        self._publish_alerts(self._key())

    def _on_check_timer(self) -> None:
        self._publish_alerts_if_changed()
        self._publish_zones()

    def _publish_alerts(self, key: tuple) -> None:
        level, needed, other = key[0], key[1], key[2]
        step = self._last_step
        arr = DiagnosticArray()
        stamp_ns = self._last_rev_ns or self.get_clock().now().nanoseconds
        arr.header.stamp = Time(nanoseconds=stamp_ns).to_msg()
        arr.header.frame_id = c.FRAME_ODOM
        alerts = step.alerts if step is not None else []
        arr.status.append(make_status(c.OVERALL_STATUS_NAME, c.ALERT_DIAG_LEVEL[level], level, {
            'level': level,
            'protection': 'degraded' if needed else 'ok',
            'faults': ','.join(needed + other),
            'n_agents': len(alerts),
            'revolution_stamp_ns': self._last_rev_ns,
            'machine_state': self._machine_state,
        }, hardware_id='geofence'))
        for a in alerts:
            ag = a.agent
            arr.status.append(make_status(f'agent/{ag.track_id}', c.ALERT_DIAG_LEVEL[a.level],
                                          a.level, {
                'track_id': ag.track_id, 'worker_id': ag.worker_id,
                'worker_name': ag.worker_name, 'identity': ag.identity,
                'zone': a.zone, 'zone_category': a.zone_category, 'level': a.level,
                'distance_to_bucket_m': a.distance_to_bucket_m,
                'time_to_entry_s': a.time_to_entry_s,
                'x_m': ag.x_m, 'y_m': ag.y_m,
                'status': ag.status, 'lost': a.lost,
            }))
        self._pub_alerts.publish(arr)
        self._last_key = key
        self._last_pub_mono = time.monotonic()
        self.published += 1

    def _publish_activities(self, step: Step) -> None:
        modifiers = [Modifier('machine', 'machine', step.machine_state)]
        if self.engine.bucket is not None:
            b = self.engine.bucket
            modifiers.append(Modifier('bucket', 'bucket', 'moving' if math.hypot(
                b.vx_mps, b.vy_mps) > self.cfg.machine.operating_bucket_speed_mps else
                'stopped', None, b.x_m, b.y_m))
        modifiers += [Modifier(d.name, d.kind, self.door_states[d.name], d.area)
                      for d in self.site.doors]
        agents = [a.agent for a in step.alerts if not a.lost]
        levels = {a.agent.track_id: (a.level, a.zone, a.zone_category) for a in step.alerts}
        acts = self.activities.update(step.stamp_ns, agents, levels, modifiers, self.resources)
        if not acts and not self._last_activity_keys:
            return
        arr = DiagnosticArray()
        arr.header.stamp = Time(nanoseconds=step.stamp_ns).to_msg()
        arr.header.frame_id = c.FRAME_ODOM
        markers = MarkerArray()
        names = {a.agent.track_id: a.agent.label for a in step.alerts}
        for act in acts:
            arr.status.append(make_status(act.key, OK, act.text, {
                'kind': act.kind, 'agent_id': act.agent_id, 'subject': act.subject,
                'state': act.state, 'start_ns': act.start_ns}))
            m = Marker()
            m.header = arr.header
            m.ns = 'activities'
            m.id = abs(hash(act.key)) % (2 ** 31)
            if act.state == ACTIVITY_ENDED:
                m.action = Marker.DELETE
            else:
                m.type = Marker.TEXT_VIEW_FACING
                m.action = Marker.ADD
                m.pose.position.x, m.pose.position.y = float(act.x_m), float(act.y_m)
                m.pose.position.z = 2.2
                m.pose.orientation.w = 1.0
                m.scale.z = 0.35
                m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 1.0, 1.0, 1.0
                m.text = f'{names.get(act.agent_id, act.agent_id)}: {act.text}'
            markers.markers.append(m)
        self._last_activity_keys = {a.key for a in acts if a.state != ACTIVITY_ENDED}
        self._pub_act.publish(arr)
        self._pub_act_markers.publish(markers)

    def _publish_zones(self, force: bool = False) -> None:
        if not (self._zones_dirty or force):
            return
        if not force and time.monotonic() - self._zones_pub_mono < self.cfg.zones_min_period_s:
            return
        self._zones_dirty = False
        self._zones_pub_mono = time.monotonic()
        zones = self.engine.zones()
        stamp = Time(nanoseconds=self._last_rev_ns or self.get_clock().now().nanoseconds)
        arr = DiagnosticArray()
        arr.header.stamp = stamp.to_msg()
        arr.header.frame_id = c.FRAME_ODOM
        markers = MarkerArray()
        clear = Marker()
        clear.action = Marker.DELETEALL
        clear.ns = 'zones'
        markers.markers.append(clear)
        z_level = self.engine.pit.site_level_m if self.engine.pit is not None else None
        z_draw = float(z_level) if z_level is not None else 0.0
        for i, z in enumerate(zones):
            arr.status.append(make_status(f'zone/{z.name}', OK, z.category, {
                'name': z.name, 'category': z.category, 'alert_level': z.alert_level,
                'source': z.source, 'frame_id': c.FRAME_ODOM,
                'wkt': shapely.to_wkt(z.polygon, rounding_precision=3)}))
            r, g, b, a = CATEGORY_RGBA.get(z.category, (1.0, 1.0, 1.0, 1.0))
            polys = z.polygon.geoms if hasattr(z.polygon, 'geoms') else [z.polygon]
            for j, poly in enumerate(polys):
                if poly.is_empty:
                    continue
                m = Marker()
                m.header = arr.header
                m.ns = 'zones'
                m.id = i * 100 + j
                m.type = Marker.LINE_STRIP
                m.action = Marker.ADD
                m.pose.orientation.w = 1.0
                m.scale.x = 0.08
                m.color.r, m.color.g, m.color.b, m.color.a = r, g, b, a
                m.points = [PointMsg(x=float(x), y=float(y), z=z_draw)
                            for x, y in poly.exterior.coords]
                m.text = z.name
                markers.markers.append(m)
        self._pub_zones.publish(arr)
        self._pub_zone_markers.publish(markers)

    def _health(self) -> tuple[int, str, dict]:
        level, needed, other = self._decision()
        now = self._mono_ns()
        values = {
            'alert_level': level, 'revolutions': self.revolutions,
            'bad_messages': self.bad_messages, 'step_ms': round(self.step_ms, 3),
            'alerts_published': self.published, 'resets_backwards': self.resets_backwards,
            'zones': len(self.engine.zones()),
            **{f'{n}_age_s': round(min(self.inputs.age_s(n, now), 1e6), 3)
               for n in (INPUT_POINTS, INPUT_ODOM, INPUT_TRACKS, INPUT_IDENTITIES)},
        }
        if needed:
            return ERROR, f'protection degraded: stale {",".join(needed)}', values
        if other or self.bad_messages:
            return WARN, f'stale {",".join(other)}' if other else 'bad messages dropped', values
        return OK, f'{level.lower()}, {values["zones"]} zone(s)', values

    def close(self) -> None:
        """Close open DANGER episodes into the log."""
        if self.log is not None:
            self.log.write(self.engine.close(self._last_rev_ns or time.time_ns()))
            self.log.close()


main = main_for(GeofenceNode)

if __name__ == '__main__':
    main()
