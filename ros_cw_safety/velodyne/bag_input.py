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
``../shared/data/vlp16_dual_nebula``) get the type registered from its known definition.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

import numpy as np
from ros_cw_safety.errors import CwSafetyError
from ros_cw_safety.velodyne import vlp16

SCAN_TYPE = 'velodyne_msgs/msg/VelodyneScan'
PACKET_TYPE = 'velodyne_msgs/msg/VelodynePacket'
CLOUD_TYPE = 'sensor_msgs/msg/PointCloud2'

VELODYNE_SCAN_MSG = """
std_msgs/Header header
velodyne_msgs/VelodynePacket[] packets
"""
VELODYNE_PACKET_MSG = """
builtin_interfaces/Time stamp
uint8[1206] data
"""


class BagInputError(CwSafetyError):
    """A bag that cannot be read or holds no VLP-16 data."""


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    types.update(get_types_from_msg(VELODYNE_PACKET_MSG, PACKET_TYPE))
    types.update(get_types_from_msg(VELODYNE_SCAN_MSG, SCAN_TYPE))
    store.register(types)
    return store


def _open(bag_path: str | Path) -> Any:
    from rosbags.rosbag2 import Reader

    path = Path(bag_path)
    if not path.exists():
        msg = f'{path}: no such bag'
        raise BagInputError(msg)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # rosbags raises several unrelated types for a corrupt bag
        msg = f'{path}: cannot open as rosbag2 ({err})'
        raise BagInputError(msg) from err
    return reader


def _connections(reader: Any, msgtype: str, topic: str | None) -> list[Any]:
    return [c for c in reader.connections
            if c.msgtype == msgtype and (topic is None or c.topic == topic)]


# PointField datatype -> numpy type (sensor_msgs/msg/PointField constants 1..8).
_PF_TYPES = {1: 'i1', 2: 'u1', 3: 'i2', 4: 'u2', 5: 'i4', 6: 'u4', 7: 'f4', 8: 'f8'}


def cloud_array(msg: Any) -> np.ndarray:
    """Structured array of a deserialised PointCloud2 (rosbags object; no rclpy needed)."""
    order = '>' if msg.is_bigendian else '<'
    names, formats, offsets = [], [], []
    for f in msg.fields:
        base = np.dtype(order + _PF_TYPES[int(f.datatype)])
        names.append(f.name)
        formats.append(base if f.count <= 1 else (base, (int(f.count),)))
        offsets.append(int(f.offset))
    dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                      'itemsize': int(msg.point_step)})
    n = int(msg.width) * int(msg.height)
    data = np.asarray(msg.data, np.uint8)
    if msg.height > 1 and msg.row_step != msg.width * msg.point_step:
        rows = data[: msg.height * msg.row_step].reshape(msg.height, msg.row_step)
        data = np.ascontiguousarray(rows[:, : msg.width * msg.point_step]).reshape(-1)
    return np.frombuffer(data.tobytes(), dtype=dtype, count=n)


def bag_kind(bag_path: str | Path, topic: str | None = None) -> str:
    """'scan' when the bag holds VelodyneScan messages, else 'cloud' for PointCloud2."""
    reader = _open(bag_path)
    try:
        if _connections(reader, SCAN_TYPE, topic):
            return 'scan'
        if _connections(reader, CLOUD_TYPE, topic):
            return 'cloud'
        found = ', '.join(sorted({f'{c.topic} ({c.msgtype})' for c in reader.connections}))
        msg = f'{bag_path}: no {SCAN_TYPE} or {CLOUD_TYPE} topic (found: {found or "none"})'
        raise BagInputError(msg)
    finally:
        reader.close()


def count_messages(bag_path: str | Path, topic: str | None = None) -> int:
    """Number of VelodyneScan or PointCloud2 messages (for progress bars)."""
    reader = _open(bag_path)
    try:
        conns = _connections(reader, SCAN_TYPE, topic) or _connections(reader, CLOUD_TYPE, topic)
        return int(sum(c.msgcount for c in conns))
    finally:
        reader.close()


def iter_scans(bag_path: str | Path,
               topic: str | None = None) -> Iterator[tuple[np.ndarray, np.ndarray, int]]:
    """Yield (payloads (N, 1206) uint8, packet stamps_ns (N,) int64, header stamp ns)."""
    store = _typestore()
    reader = _open(bag_path)
    try:
        conns = _connections(reader, SCAN_TYPE, topic)
        if not conns:
            msg = f'{bag_path}: no {SCAN_TYPE} topic'
            raise BagInputError(msg)
        for conn, _t, raw in reader.messages(connections=conns):
            try:
                scan = store.deserialize_cdr(raw, conn.msgtype)
            except Exception:  # noqa: BLE001 - a corrupt message is skipped, not fatal
                continue
            pkts = scan.packets
            n = len(pkts)
            payloads = np.zeros((n, vlp16.DATA_PACKET_SIZE), np.uint8)
            stamps = np.zeros(n, np.int64)
            for i, p in enumerate(pkts):
                payloads[i] = np.asarray(p.data, np.uint8)[: vlp16.DATA_PACKET_SIZE]
                stamps[i] = int(p.stamp.sec) * 1_000_000_000 + int(p.stamp.nanosec)
            hs = scan.header.stamp
            yield payloads, stamps, int(hs.sec) * 1_000_000_000 + int(hs.nanosec)
    finally:
        reader.close()


def iter_packets(bag_path: str | Path, topic: str | None = None) -> Iterator[tuple[bytes, int]]:
    """Yield (payload bytes, stamp_ns) of every packet of every VelodyneScan, in bag order."""
    for payloads, stamps, _ in iter_scans(bag_path, topic):
        for row, stamp in zip(payloads, stamps, strict=False):
            yield row.tobytes(), int(stamp)


def iter_clouds(bag_path: str | Path,
                topic: str | None = None) -> Iterator[tuple[np.ndarray, int]]:
    """Yield (structured points, header stamp ns) of every PointCloud2 message."""
    store = _typestore()
    reader = _open(bag_path)
    try:
        conns = _connections(reader, CLOUD_TYPE, topic)
        if not conns:
            msg = f'{bag_path}: no {CLOUD_TYPE} topic'
            raise BagInputError(msg)
        for conn, _t, raw in reader.messages(connections=conns):
            try:
                msg_obj = store.deserialize_cdr(raw, conn.msgtype)
                pts = cloud_array(msg_obj)
            except Exception:  # noqa: BLE001 - a corrupt message is skipped, not fatal
                continue
            hs = msg_obj.header.stamp
            yield pts, int(hs.sec) * 1_000_000_000 + int(hs.nanosec)
    finally:
        reader.close()
