"""
The extraction node: point cloud revolutions in, labelled cloud + candidates out.

Subscribes ``velodyne_points`` (PointCloud2, POINT_DTYPE) and, for a moving scanner,
``odom`` (nav_msgs/Odometry, odom -> velodyne, matched to the revolution by stamp). Publishes
``extraction/labelled_points`` (PointCloud2, contract.LABELLED_POINT_DTYPE),
``extraction/candidates`` (PointCloud2 table of contract.CANDIDATE_DTYPE, reliable),
``extraction/markers`` (MarkerArray: DELETEALL, then one box per candidate, class in ns,
id = candidate id) and its health with per-stage timings on /diagnostics.

The callback only queues the message; a worker thread extracts and publishes, so the executor
never blocks (one revolution queued at most: when extraction falls behind the oldest is
dropped and counted).
"""

from __future__ import annotations

import collections
import queue
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node
from ros_cw_safety import contract
from ros_cw_safety.config import meta, validate
from ros_cw_safety.extraction.config import (
    BackgroundConfig,
    ClassifyConfig,
    ClusteringConfig,
    ExtractionConfig,
    GroundConfig,
    MachineConfig,
    RangeImageConfig,
)
from ros_cw_safety.extraction.pipeline import STAGES, Extractor
from ros_cw_safety.points import POINT_DTYPE
from ros_cw_safety.ros.diagnostics import ERROR, OK, WARN, HealthReporter
from ros_cw_safety.ros.node_main import log_effective_config, main_for
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.pointcloud2 import PointCloudFormatError, from_msg, to_msg
from ros_cw_safety.ros.poses import odom_pose
from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS
from ros_cw_safety.ros.stamps import stamp_to_ns
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

_COLOURS = {
    contract.CLASS_UNKNOWN: (0.6, 0.6, 0.6),
    contract.CLASS_WORKER: (1.0, 0.5, 0.0),
    contract.CLASS_BUCKET: (1.0, 0.0, 0.0),
    contract.CLASS_VEHICLE: (0.2, 0.4, 1.0),
    contract.CLASS_STATIC: (0.4, 0.8, 0.4),
    contract.CLASS_OTHER: (0.8, 0.8, 0.2),
}


@dataclass(frozen=True)
class ExtractionNodeConfig:
    """Parameters of the extraction node (sections are the core's config sections)."""

    input_timeout_s: float = field(
        default=0.5, metadata=meta('No revolution for this long is reported as an ERROR.',
                                   min=0.05, max=60.0))
    odom_tolerance_s: float = field(
        default=0.05, metadata=meta('An odometry pose within this of the revolution stamp '
                                    'is its pose.', min=0.0, max=1.0))
    odom_max_age_s: float = field(
        default=0.3, metadata=meta('Without a matching pose, the newest one is used when '
                                   'this recent; else the static map is skipped.',
                                   min=0.0, max=5.0))
    publish_labelled: bool = field(
        default=True, metadata=meta('Publish the labelled cloud.'))
    range_image: RangeImageConfig = field(default_factory=RangeImageConfig)
    ground: GroundConfig = field(default_factory=GroundConfig)
    clustering: ClusteringConfig = field(default_factory=ClusteringConfig)
    classify: ClassifyConfig = field(default_factory=ClassifyConfig)
    machine: MachineConfig = field(default_factory=MachineConfig)
    background: BackgroundConfig = field(default_factory=BackgroundConfig)

    def __post_init__(self) -> None:
        validate(self)

    def extraction(self) -> ExtractionConfig:
        """The core's config."""
        return ExtractionConfig(range_image=self.range_image, ground=self.ground,
                                clustering=self.clustering, classify=self.classify,
                                machine=self.machine, background=self.background)




def candidate_markers(cands: np.ndarray, header: Header) -> MarkerArray:
    """DELETEALL, then one CUBE per candidate (ns = class name, id = candidate id)."""
    arr = MarkerArray()
    clear = Marker()
    clear.header = header
    clear.action = Marker.DELETEALL
    arr.markers.append(clear)
    for row in cands:
        m = Marker()
        m.header = header
        m.ns = contract.CLASS_NAMES.get(int(row['object_class']), 'unknown')
        m.id = int(row['id'])
        m.type = Marker.CUBE
        m.action = Marker.ADD
        m.pose.position.x = float(row['min_x'] + row['max_x']) / 2
        m.pose.position.y = float(row['min_y'] + row['max_y']) / 2
        m.pose.position.z = float(row['min_z'] + row['max_z']) / 2
        m.pose.orientation.w = 1.0
        m.scale.x = max(float(row['max_x'] - row['min_x']), 0.05)
        m.scale.y = max(float(row['max_y'] - row['min_y']), 0.05)
        m.scale.z = max(float(row['max_z'] - row['min_z']), 0.05)
        r, g, b = _COLOURS.get(int(row['object_class']), (0.6, 0.6, 0.6))
        m.color.r, m.color.g, m.color.b = r, g, b
        m.color.a = 0.5 if row['moving'] else 0.25
        arr.markers.append(m)
    return arr


class ExtractionNode(Node):
    """Thin node around :class:`~ros_cw_safety.extraction.pipeline.Extractor`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('extraction', **kwargs)
        self.cfg: ExtractionNodeConfig = declare_config(self, ExtractionNodeConfig)
        log_effective_config(self, self.cfg)
        self._extractor = Extractor(self.cfg.extraction())
        self._pub_labelled = self.create_publisher(PointCloud2, contract.TOPIC_LABELLED,
                                                   SENSOR_QOS)
        self._pub_cands = self.create_publisher(PointCloud2, contract.TOPIC_CANDIDATES,
                                                RELIABLE_QOS)
        self._pub_markers = self.create_publisher(MarkerArray, contract.TOPIC_CANDIDATE_MARKERS,
                                                  RELIABLE_QOS)
        self._queue: queue.Queue = queue.Queue(maxsize=1)
        self._lock = threading.Lock()
        self._poses: collections.deque = collections.deque(maxlen=100)
        self._stats = {'revolutions': 0, 'dropped': 0, 'bad_points': 0, 'bad_messages': 0,
                       'no_pose': 0, 'candidates': 0, 'workers': 0}
        self._timings = {k: 0.0 for k in STAGES}
        self._last_rx = None
        self._rx_times: collections.deque = collections.deque(maxlen=50)
        self._static_used = True
        self._stop = threading.Event()
        self.create_subscription(PointCloud2, contract.TOPIC_POINTS, self._on_points,
                                 SENSOR_QOS)
        if self.cfg.background.mode == 'odometry':
            self.create_subscription(Odometry, contract.TOPIC_ODOM, self._on_odom,
                                     RELIABLE_QOS)
        self._health = HealthReporter(self, 'extraction')
        self._health.on_publish(self._health_values)
        self._worker = threading.Thread(target=self._run, name='extraction', daemon=True)
        self._worker.start()

    # --- callbacks (never block) ---------------------------------------------------------------
    def _on_points(self, msg: PointCloud2) -> None:
        now = time.monotonic()
        with self._lock:
            self._last_rx = now
            self._rx_times.append(now)
        try:
            self._queue.put_nowait(msg)
        except queue.Full:
            try:
                self._queue.get_nowait()
                with self._lock:
                    self._stats['dropped'] += 1
            except queue.Empty:
                pass
            self._queue.put_nowait(msg)

    def _on_odom(self, msg: Odometry) -> None:
        pose = odom_pose(msg)
        if pose is None:  # not a pose: never used for the static map
            return
        with self._lock:
            self._poses.append((stamp_to_ns(msg.header.stamp), pose))

    # --- worker ----------------------------------------------------------------------------------
    def _pose_for(self, stamp_ns: int) -> np.ndarray | None:
        if self.cfg.background.mode != 'odometry':
            return None
        with self._lock:
            poses = list(self._poses)
        if not poses:
            return None
        stamps = np.array([p[0] for p in poses], dtype=np.int64)
        i = int(np.argmin(np.abs(stamps - stamp_ns)))
        if abs(stamps[i] - stamp_ns) <= self.cfg.odom_tolerance_s * 1e9:
            return poses[i][1]
        newest = int(np.argmax(stamps))
        if abs(stamp_ns - stamps[newest]) <= self.cfg.odom_max_age_s * 1e9:
            return poses[newest][1]
        return None

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                self._process(msg)
            except PointCloudFormatError as err:
                with self._lock:
                    self._stats['bad_messages'] += 1
                self.get_logger().warn(f'dropped a malformed point cloud: {err}',
                                       throttle_duration_sec=5.0)
            except Exception as err:  # noqa: BLE001 - keep the graph running, report it
                with self._lock:
                    self._stats['bad_messages'] += 1
                self.get_logger().error(f'extraction failed on a revolution: {err!r}',
                                        throttle_duration_sec=5.0)

    def _process(self, msg: PointCloud2) -> None:
        cloud = from_msg(msg)
        missing = [n for n in ('x', 'y', 'z', 'intensity', 'ring') if n not in cloud.dtype.names]
        if missing:
            raise PointCloudFormatError(f'missing fields {missing}')
        pts = np.zeros(cloud.shape[0], dtype=POINT_DTYPE)
        for name in POINT_DTYPE.names:
            if name in cloud.dtype.names:
                pts[name] = cloud[name]
        stamp_ns = stamp_to_ns(msg.header.stamp)
        pose = self._pose_for(stamp_ns)
        res = self._extractor.process(pts, stamp_ns, sensor_pose=pose)
        header = Header(stamp=msg.header.stamp, frame_id=msg.header.frame_id
                        or contract.FRAME_SENSOR)
        self._pub_cands.publish(to_msg(res.candidates, header))
        self._pub_markers.publish(candidate_markers(res.candidates, header))
        if self.cfg.publish_labelled:
            self._pub_labelled.publish(to_msg(res.labelled_points(pts), header))
        with self._lock:
            self._stats['revolutions'] += 1
            self._stats['bad_points'] += res.n_bad
            self._stats['candidates'] = int(res.candidates.size)
            self._stats['workers'] = int(np.count_nonzero(
                res.candidates['object_class'] == contract.CLASS_WORKER))
            if self.cfg.background.mode == 'odometry' and pose is None:
                self._stats['no_pose'] += 1
            self._static_used = res.static_map_used
            self._timings = dict(res.timings_ms)

    # --- health ----------------------------------------------------------------------------------
    def _health_values(self) -> tuple[int, str, dict]:
        now = time.monotonic()
        with self._lock:
            stats = dict(self._stats)
            timings = dict(self._timings)
            last = self._last_rx
            rx = [t for t in self._rx_times if now - t <= 2.0]
            static_used = self._static_used
        values: dict = {f'{k}_ms': v for k, v in timings.items()}
        values.update(stats)
        values['input_rate_hz'] = len(rx) / 2.0
        values['input_age_s'] = (now - last) if last is not None else -1.0
        values['static_map'] = static_used
        if last is None:
            return ERROR, 'no point clouds received', values
        if now - last > self.cfg.input_timeout_s:
            return ERROR, f'point clouds stale ({now - last:.1f} s)', values
        if self.cfg.background.mode == 'odometry' and not static_used:
            return WARN, 'no odometry pose: static map skipped', values
        return OK, 'ok', values

    def close(self) -> None:
        """Stop the worker thread."""
        self._stop.set()
        self._worker.join(timeout=2.0)


main = main_for(ExtractionNode)

if __name__ == '__main__':
    main()
