"""
Read VLP-16 data from rosbag2 (sqlite3 or MCAP) with ``rosbags``.

Public API::

    iter_packets(bag_path, topic=None) -> Iterator[tuple[bytes, int]]
        (payload, stamp_ns) of every raw packet of every velodyne_msgs/msg/VelodyneScan
        message, in bag order; stamp_ns is the packet's own stamp (the driver's receive time).
    iter_scans(bag_path, topic=None) -> Iterator[tuple[np.ndarray, np.ndarray, int]]
        (payloads (N, 1206) uint8, stamps_ns (N,) int64, header stamp ns) per VelodyneScan.
    iter_clouds(bag_path, topic=None) -> Iterator[tuple[np.ndarray, int]]
        (structured points, header stamp ns) of every sensor_msgs/msg/PointCloud2 message.
    bag_kind(bag_path) -> 'scan' | 'cloud'

VelodyneScan is the raw-packet format of the ROS Velodyne driver and Autoware's nebula; bags
recorded without message definitions (rosbag2 storage version < 6, e.g.
``../shared/data/vlp16_dual_nebula``) get the type registered from its known definition. Bags are
opened through :mod:`ros_cw_safety.bag.reader`, so a truncated recording decodes up to the damage.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

import numpy as np
from ros_cw_safety.bag.reader import VELODYNE_SCAN, Bag, make_typestore, open_bag
from ros_cw_safety.errors import CwSafetyError
from ros_cw_safety.points import dtype_from_fields, points_from_buffer
from ros_cw_safety.velodyne import vlp16

SCAN_TYPE = VELODYNE_SCAN
CLOUD_TYPE = 'sensor_msgs/msg/PointCloud2'


class BagInputError(CwSafetyError):
    """A bag that cannot be read or holds no VLP-16 data."""


def _open(bag_path: str | Path) -> Bag:
    # The project's one bag reader: both storages, split bags, salvage of a truncated file.
    try:
        return open_bag(bag_path)
    except CwSafetyError as err:
        raise BagInputError(str(err)) from err


def _topics(bag: Bag, msgtype: str, topic: str | None) -> list[str]:
    return [t.name for t in bag.topics.values()
            if t.msgtype == msgtype and (topic is None or t.name == topic)]


def cloud_array(msg: Any) -> np.ndarray:
    """Structured array of a deserialised PointCloud2 (rosbags object; no rclpy needed)."""
    dtype = dtype_from_fields(msg.fields, msg.point_step, msg.is_bigendian)
    return points_from_buffer(np.asarray(msg.data, np.uint8), dtype, msg.width, msg.height,
                              msg.row_step)


def bag_kind(bag_path: str | Path, topic: str | None = None) -> str:
    """'scan' when the bag holds VelodyneScan messages, else 'cloud' for PointCloud2."""
    with _open(bag_path) as bag:
        if _topics(bag, SCAN_TYPE, topic):
            return 'scan'
        if _topics(bag, CLOUD_TYPE, topic):
            return 'cloud'
        found = ', '.join(sorted(f'{t.name} ({t.msgtype})' for t in bag.topics.values()))
        msg = f'{bag_path}: no {SCAN_TYPE} or {CLOUD_TYPE} topic (found: {found or "none"})'
        raise BagInputError(msg)


def count_messages(bag_path: str | Path, topic: str | None = None) -> int:
    """Number of VelodyneScan or PointCloud2 messages (for progress bars)."""
    with _open(bag_path) as bag:
        names = _topics(bag, SCAN_TYPE, topic) or _topics(bag, CLOUD_TYPE, topic)
        return int(sum(bag.topics[n].message_count for n in names))


def iter_scans(bag_path: str | Path,
               topic: str | None = None) -> Iterator[tuple[np.ndarray, np.ndarray, int]]:
    """Yield (payloads (N, 1206) uint8, packet stamps_ns (N,) int64, header stamp ns)."""
    with _open(bag_path) as bag:
        names = _topics(bag, SCAN_TYPE, topic)
        if not names:
            msg = f'{bag_path}: no {SCAN_TYPE} topic'
            raise BagInputError(msg)
        store = make_typestore(bag)
        for _topic, _t, raw in bag.messages(names):
            try:
                scan = store.deserialize_cdr(raw, SCAN_TYPE)
            except Exception:  # noqa: BLE001 - a corrupt message is skipped, not fatal
                continue
            pkts = scan.packets
            n = len(pkts)
            payloads = np.zeros((n, vlp16.DATA_PACKET_SIZE), np.uint8)
            stamps = np.zeros(n, np.int64)
            for i, p in enumerate(pkts):  # per packet (75 per revolution), not per point
                payloads[i] = np.asarray(p.data, np.uint8)[: vlp16.DATA_PACKET_SIZE]
                stamps[i] = int(p.stamp.sec) * 1_000_000_000 + int(p.stamp.nanosec)
            hs = scan.header.stamp
            yield payloads, stamps, int(hs.sec) * 1_000_000_000 + int(hs.nanosec)


def iter_packets(bag_path: str | Path, topic: str | None = None) -> Iterator[tuple[bytes, int]]:
    """Yield (payload bytes, stamp_ns) of every packet of every VelodyneScan, in bag order."""
    for payloads, stamps, _ in iter_scans(bag_path, topic):
        for row, stamp in zip(payloads, stamps, strict=False):
            yield row.tobytes(), int(stamp)


def iter_clouds(bag_path: str | Path,
                topic: str | None = None) -> Iterator[tuple[np.ndarray, int]]:
    """Yield (structured points, header stamp ns) of every PointCloud2 message."""
    with _open(bag_path) as bag:
        names = _topics(bag, CLOUD_TYPE, topic)
        if not names:
            msg = f'{bag_path}: no {CLOUD_TYPE} topic'
            raise BagInputError(msg)
        store = make_typestore(bag)
        for _topic, _t, raw in bag.messages(names):
            try:
                msg_obj = store.deserialize_cdr(raw, CLOUD_TYPE)
                pts = cloud_array(msg_obj)
            except Exception:  # noqa: BLE001 - a corrupt message is skipped, not fatal
                continue
            hs = msg_obj.header.stamp
            yield pts, int(hs.sec) * 1_000_000_000 + int(hs.nanosec)
