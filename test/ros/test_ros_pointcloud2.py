"""Structured arrays <-> PointCloud2 keep names, offsets, padding and values."""

from __future__ import annotations

import numpy as np
import pytest
from ros_cw_safety.contract import CANDIDATE_DTYPE
from ros_cw_safety.points import POINT_DTYPE, empty_points
from ros_cw_safety.ros.pointcloud2 import PointCloudFormatError, from_msg, to_msg
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header


def _points(n: int) -> np.ndarray:
    rng = np.random.default_rng(1)
    p = empty_points(n)
    for f in ('x', 'y', 'z', 'intensity', 'time'):
        p[f] = rng.normal(size=n)
    p['ring'] = rng.integers(0, 16, n)
    p['return_type'] = 1
    return p


def test_point_layout_round_trips_with_explicit_offsets_and_padding() -> None:
    pts = _points(1000)
    msg = to_msg(pts, Header(frame_id='velodyne'))
    assert msg.point_step == 24 and msg.width == 1000 and msg.height == 1
    assert [(f.name, f.offset, f.datatype) for f in msg.fields] == [
        ('x', 0, PointField.FLOAT32), ('y', 4, PointField.FLOAT32),
        ('z', 8, PointField.FLOAT32), ('intensity', 12, PointField.FLOAT32),
        ('ring', 16, PointField.UINT16), ('return_type', 18, PointField.UINT8),
        ('time', 20, PointField.FLOAT32)]
    back = from_msg(msg)
    assert back.dtype.itemsize == POINT_DTYPE.itemsize
    for name in POINT_DTYPE.names:
        np.testing.assert_array_equal(back[name], pts[name])


def test_candidate_table_round_trips() -> None:
    table = np.zeros(3, dtype=CANDIDATE_DTYPE)
    table['id'] = [0, 1, 2]
    table['x'] = [1.5, -2.0, 3.25]
    table['n_points'] = [10, 20, 30]
    back = from_msg(to_msg(table, Header()))
    np.testing.assert_array_equal(back['x'], table['x'])
    np.testing.assert_array_equal(back['n_points'], table['n_points'])


def test_empty_cloud_round_trips() -> None:
    back = from_msg(to_msg(empty_points(0), Header()))
    assert back.size == 0 and back.dtype.names == POINT_DTYPE.names


def test_foreign_layout_with_other_field_order_is_read_by_name() -> None:
    # e.g. a velodyne_pointcloud XYZIRT cloud with packed ring/time (point_step 22)
    msg = PointCloud2(height=1, width=2, point_step=22, row_step=44, is_bigendian=False)
    msg.fields = [PointField(name=n, offset=o, datatype=t, count=1) for n, o, t in (
        ('x', 0, 7), ('y', 4, 7), ('z', 8, 7), ('intensity', 12, 7), ('ring', 16, 4),
        ('time', 18, 7))]
    raw = np.zeros(2, dtype=np.dtype({'names': ['x', 'ring', 'time'],
                                      'formats': ['<f4', '<u2', '<f4'],
                                      'offsets': [0, 16, 18], 'itemsize': 22}))
    raw['x'] = [1.0, 2.0]
    raw['ring'] = [3, 15]
    raw['time'] = [0.0, 0.05]
    msg.data = raw.tobytes()
    back = from_msg(msg)
    np.testing.assert_array_equal(back['ring'], [3, 15])
    np.testing.assert_allclose(back['time'], [0.0, 0.05])


def test_short_data_is_a_format_error_not_a_crash() -> None:
    msg = to_msg(_points(10), Header())
    msg.data = msg.data[:100]
    with pytest.raises(PointCloudFormatError, match='data holds 100 bytes'):
        from_msg(msg)
