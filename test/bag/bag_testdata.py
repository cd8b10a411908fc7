"""Bags for the bag tests: PointCloud2 revolutions and small std_msgs, in MCAP or sqlite3."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from ros_cw_safety.points import POINT_DTYPE

REVOLUTION_NS = 100_000_000  # VLP-16 at 600 rpm
T0_NS = 1_700_000_000_000_000_000


def revolution_points(i: int, n: int = 2000) -> np.ndarray:
    """A small deterministic cloud whose first point's x encodes the revolution number."""
    rng = np.random.default_rng(i)
    pts = np.zeros(n, POINT_DTYPE)
    pts['x'] = rng.uniform(-10, 10, n)
    pts['x'][0] = float(i)
    pts['y'] = rng.uniform(-10, 10, n)
    pts['z'] = rng.uniform(-1, 2, n)
    pts['intensity'] = rng.uniform(0, 255, n)
    pts['ring'] = rng.integers(0, 16, n)
    pts['time'] = np.linspace(0, 0.0999, n, dtype=np.float32)
    return pts


def points_cdr(i: int, stamp_ns: int, n: int = 2000) -> bytes:
    """Serialized sensor_msgs/PointCloud2 (rclpy's own CDR, as a recorder gets it)."""
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from ros_cw_safety.ros.pointcloud2 import to_msg
    from std_msgs.msg import Header

    header = Header(frame_id='velodyne', stamp=Time(sec=stamp_ns // 1_000_000_000,
                                                   nanosec=stamp_ns % 1_000_000_000))
    return serialize_message(to_msg(revolution_points(i, n), header))


def write_points_bag(path: Path, n_revolutions: int, storage: str = 'mcap',
                     topic: str = '/velodyne_points', n_points: int = 2000,
                     offered_qos: list | None = None) -> list[tuple[int, int]]:
    """A bag of revolutions 100 ms apart; returns [(bag_ns, header stamp ns)]."""
    from ros_cw_safety.bag.reader import make_typestore

    store = make_typestore()
    out = []
    if storage == 'mcap':
        from ros_cw_safety.bag.writer import BagWriter

        w = BagWriter(path, typestore=store)
        h = w.add_topic(topic, 'sensor_msgs/msg/PointCloud2', offered_qos=offered_qos or [])
        for i in range(n_revolutions):
            stamp = T0_NS + i * REVOLUTION_NS
            w.write(h, stamp + 5_000_000, points_cdr(i, stamp, n_points))
            out.append((stamp + 5_000_000, stamp))
        w.close()
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
            conn = w.add_connection(topic, 'sensor_msgs/msg/PointCloud2', typestore=store,
                                    offered_qos_profiles=offered_qos or [])
            for i in range(n_revolutions):
                stamp = T0_NS + i * REVOLUTION_NS
                w.write(conn, stamp + 5_000_000, points_cdr(i, stamp, n_points))
                out.append((stamp + 5_000_000, stamp))
    return out
