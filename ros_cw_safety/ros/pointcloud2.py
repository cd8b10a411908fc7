"""
Structured numpy arrays <-> sensor_msgs/PointCloud2, zero-copy on read.

Written once for the project (sensor_msgs_py is not in the PyPI wheel set). Any structured
dtype with explicit offsets maps onto PointFields; padding stays in ``point_step``.
"""

from __future__ import annotations

import array
import sys

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

_NP_TO_PF = {
    np.dtype('int8'): PointField.INT8,
    np.dtype('uint8'): PointField.UINT8,
    np.dtype('int16'): PointField.INT16,
    np.dtype('uint16'): PointField.UINT16,
    np.dtype('int32'): PointField.INT32,
    np.dtype('uint32'): PointField.UINT32,
    np.dtype('float32'): PointField.FLOAT32,
    np.dtype('float64'): PointField.FLOAT64,
}
_PF_TO_NP = {v: k for k, v in _NP_TO_PF.items()}


class PointCloudFormatError(ValueError):
    """A PointCloud2 whose fields or sizes cannot be read as a structured array."""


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


def dtype_from_fields(fields: list[PointField], point_step: int, big_endian: bool) -> np.dtype:
    """Structured dtype described by PointFields (count > 1 becomes a sub-array)."""
    order = '>' if big_endian else '<'
    names, formats, offsets = [], [], []
    for f in fields:
        if f.datatype not in _PF_TO_NP:
            msg = f'field {f.name}: unknown PointField datatype {f.datatype}'
            raise PointCloudFormatError(msg)
        base = _PF_TO_NP[f.datatype].newbyteorder(order)
        names.append(f.name)
        formats.append(base if f.count <= 1 else (base, (f.count,)))
        offsets.append(f.offset)
    try:
        return np.dtype(
            {'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': point_step}
        )
    except ValueError as err:
        raise PointCloudFormatError(f'fields do not fit point_step {point_step}: {err}') from err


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
    dtype = dtype_from_fields(list(msg.fields), msg.point_step, msg.is_bigendian)
    n = msg.width * msg.height
    data = msg.data
    raw = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    if raw.size < n * msg.point_step:
        need = n * msg.point_step
        raise PointCloudFormatError(f'data holds {raw.size} bytes, {n} points need {need}')
    if msg.row_step and msg.height > 1 and msg.row_step != msg.width * msg.point_step:
        rows = raw[: msg.height * msg.row_step].reshape(msg.height, msg.row_step)
        raw = np.ascontiguousarray(rows[:, : msg.width * msg.point_step]).reshape(-1)
    return np.frombuffer(raw, dtype=dtype, count=n)
