"""
Structured numpy arrays <-> sensor_msgs/PointCloud2, zero-copy on read.

Written once for the project (sensor_msgs_py is not in the PyPI wheel set). Any structured
dtype with explicit offsets maps onto PointFields; padding stays in ``point_step``.
"""

from __future__ import annotations

import array
import sys

import numpy as np
from ros_cw_safety.points import (
    POINTFIELD_TYPES,
    PointCloudFormatError,
    dtype_from_fields,
    points_from_buffer,
)
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

# numpy type -> PointField datatype: the inverse of the one pure table (sensor_msgs constants).
_NP_TO_PF = {np_type: datatype for datatype, np_type in POINTFIELD_TYPES.items()}

# PointCloudFormatError and dtype_from_fields live in the pure points module; kept importable here.
__all__ = ['PointCloudFormatError', 'dtype_from_fields', 'fields_from_dtype', 'from_msg', 'to_msg']


def fields_from_dtype(dtype: np.dtype) -> list[PointField]:
    """PointFields for a structured dtype (names, offsets, datatypes, count 1)."""
    fields = []
    for name in dtype.names:
        sub, offset = dtype.fields[name][:2]
        base = sub.newbyteorder('=') if sub.byteorder not in ('=', '|') else sub
        if base not in _NP_TO_PF:
            raise PointCloudFormatError(f'field {name}: dtype {sub} has no PointField type')
        fields.append(PointField(name=name, offset=offset, datatype=_NP_TO_PF[base], count=1))
    return fields


def to_msg(points: np.ndarray, header: Header) -> PointCloud2:
    """Unordered (height 1) PointCloud2 of a structured array; data filled via array('B')."""
    points = np.ascontiguousarray(points)
    msg = PointCloud2()
    msg.header = header
    msg.height = 1
    msg.width = int(points.shape[0])
    msg.fields = fields_from_dtype(points.dtype)
    msg.is_bigendian = sys.byteorder == 'big'
    msg.point_step = points.dtype.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = True
    # array('B').frombytes is ~45 us per revolution; assigning bytes costs tens of ms when
    # ROS_PYTHON_CHECK_FIELDS is set.
    buf = array.array('B')
    buf.frombytes(points.view(np.uint8).reshape(-1).data if points.size else b'')
    msg.data = buf
    return msg


def from_msg(msg: PointCloud2) -> np.ndarray:
    """Structured array view of a PointCloud2's data (no copy; read-only)."""
    dtype = dtype_from_fields(msg.fields, msg.point_step, msg.is_bigendian)
    return points_from_buffer(msg.data, dtype, msg.width, msg.height, msg.row_step)
