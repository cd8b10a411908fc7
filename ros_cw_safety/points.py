"""
The one point layout of the project (pure numpy).

``POINT_DTYPE`` is the velodyne_pointcloud XYZIRT layout that downstream tools expect, plus a
return type, with explicit offsets (padding is part of the layout, never assumed away):

=========== ======= ====== =====================================================
field       dtype   offset meaning
=========== ======= ====== =====================================================
x, y, z     float32 0,4,8  metres, sensor frame ``velodyne`` (REP 103: x fwd, z up)
intensity   float32 12     calibrated reflectivity, 0..255
ring        uint16  16     laser ring by elevation order, 0 = lowest (-15 deg)
return_type uint8   18     RETURN_* constant below
time        float32 20     seconds relative to the cloud's header stamp
=========== ======= ====== =====================================================
"""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np

POINT_DTYPE = np.dtype(
    {
        'names': ['x', 'y', 'z', 'intensity', 'ring', 'return_type', 'time'],
        'formats': ['<f4', '<f4', '<f4', '<f4', '<u2', 'u1', '<f4'],
        'offsets': [0, 4, 8, 12, 16, 18, 20],
        'itemsize': 24,
    }
)

# return_type values (the VLP-16 manual's return modes; in dual mode each block pair holds the
# last return and the strongest, or the second strongest when both are the same).
RETURN_STRONGEST = 1
RETURN_LAST = 2
RETURN_SECOND_STRONGEST = 3

# Labels of the extraction's labelled cloud (field ``label``).
LABEL_UNKNOWN = 0
LABEL_GROUND = 1
LABEL_OBJECT = 2
LABEL_WORKER = 3
LABEL_BUCKET = 4
LABEL_VEHICLE = 5
LABEL_STATIC = 6
LABEL_NOISE = 7


# sensor_msgs/msg/PointField datatype constants (INT8 = 1 .. FLOAT64 = 8) -> numpy type.
POINTFIELD_TYPES = {1: np.dtype('i1'), 2: np.dtype('u1'), 3: np.dtype('i2'), 4: np.dtype('u2'),
                    5: np.dtype('i4'), 6: np.dtype('u4'), 7: np.dtype('f4'), 8: np.dtype('f8')}


class PointCloudFormatError(ValueError):
    """A PointCloud2 whose fields or sizes cannot be read as a structured array."""


def dtype_from_fields(fields: Iterable[Any], point_step: int, big_endian: bool) -> np.dtype:
    """
    Structured dtype described by PointFields (count > 1 becomes a sub-array).

    ``fields`` are anything with ``name``, ``offset``, ``datatype`` and ``count`` (rclpy's
    PointField or a rosbags-deserialised one): one table for the live nodes and bag readers.
    """
    order = '>' if big_endian else '<'
    names, formats, offsets = [], [], []
    for f in fields:
        if int(f.datatype) not in POINTFIELD_TYPES:
            msg = f'field {f.name}: unknown PointField datatype {f.datatype}'
            raise PointCloudFormatError(msg)
        base = POINTFIELD_TYPES[int(f.datatype)].newbyteorder(order)
        names.append(f.name)
        formats.append(base if f.count <= 1 else (base, (int(f.count),)))
        offsets.append(int(f.offset))
    try:
        return np.dtype(
            {'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': int(point_step)}
        )
    except ValueError as err:
        msg = f'fields do not fit point_step {point_step}: {err}'
        raise PointCloudFormatError(msg) from err


def points_from_buffer(data: Any, dtype: np.dtype, width: int, height: int,
                       row_step: int) -> np.ndarray:
    """
    Structured points of a PointCloud2's ``data`` (a view when rows are unpadded; read-only).

    Rows padded beyond ``width * point_step`` (organised clouds) are compacted first.
    """
    n = int(width) * int(height)
    raw = data if isinstance(data, np.ndarray) else np.frombuffer(data, dtype=np.uint8)
    need = n * dtype.itemsize
    if raw.size < need:
        msg = f'data holds {raw.size} bytes, {n} points need {need}'
        raise PointCloudFormatError(msg)
    if row_step and height > 1 and row_step != width * dtype.itemsize:
        rows = raw[: height * row_step].reshape(height, row_step)
        raw = np.ascontiguousarray(rows[:, : width * dtype.itemsize]).reshape(-1)
    return np.frombuffer(raw, dtype=dtype, count=n)


def empty_points(n: int = 0) -> np.ndarray:
    """Zero-filled structured array of ``n`` points in :data:`POINT_DTYPE`."""
    return np.zeros(n, dtype=POINT_DTYPE)


def xyz(points: np.ndarray) -> np.ndarray:
    """(N, 3) float64 copy of the coordinates of a structured point array."""
    return np.stack([points['x'], points['y'], points['z']], axis=1).astype(np.float64)
