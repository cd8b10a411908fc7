"""velodyne.bag_input reads other drivers' PointCloud2 bags through the project's bag reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from ros_cw_safety.bag.reader import make_typestore
from ros_cw_safety.points import POINT_DTYPE
from ros_cw_safety.velodyne import bag_input
from rosbags.rosbag2 import StoragePlugin, Writer

T0_NS = 1_700_000_000_000_000_000
FIELDS = [('x', 0, 7), ('y', 4, 7), ('z', 8, 7), ('intensity', 12, 7), ('ring', 16, 4),
          ('return_type', 18, 2), ('time', 20, 7)]


def _cloud(store, i: int, n: int, stamp_ns: int, row_pad: int = 0):
    """A PointCloud2 of ``n`` points; organised in two rows padded by ``row_pad`` bytes."""
    types = store.types
    pts = np.zeros(n, POINT_DTYPE)
    pts['x'] = np.arange(n) + 1000 * i
    pts['ring'] = np.arange(n) % 16
    height = 2 if row_pad else 1
    width = n // height
    rows = pts.view(np.uint8).reshape(height, width * POINT_DTYPE.itemsize)
    data = np.concatenate([rows, np.full((height, row_pad), 0xAB, np.uint8)], axis=1)
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=stamp_ns // 10**9,
                                                   nanosec=stamp_ns % 10**9),
        frame_id='velodyne')
    fields = [types['sensor_msgs/msg/PointField'](name=nm, offset=off, datatype=dt, count=1)
              for nm, off, dt in FIELDS]
    msg = types['sensor_msgs/msg/PointCloud2'](
        header=header, height=height, width=width, fields=fields, is_bigendian=False,
        point_step=POINT_DTYPE.itemsize, row_step=width * POINT_DTYPE.itemsize + row_pad,
        data=data.reshape(-1), is_dense=True)
    return pts, store.serialize_cdr(msg, 'sensor_msgs/msg/PointCloud2')


def _write(path: Path, clouds: list[bytes], storage: StoragePlugin) -> None:
    store = make_typestore()
    with Writer(path, version=9, storage_plugin=storage) as w:
        conn = w.add_connection('/points_raw', 'sensor_msgs/msg/PointCloud2', typestore=store)
        for i, cdr in enumerate(clouds):
            w.write(conn, T0_NS + i * 100_000_000, cdr)


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_point_clouds_of_another_driver_read_back_with_their_stamps(tmp_path, storage):
    store = make_typestore()
    made = [_cloud(store, i, 64, T0_NS + i * 100_000_000, row_pad=8 * (i % 2)) for i in range(5)]
    _write(tmp_path / 'bag', [cdr for _, cdr in made], storage)
    assert bag_input.bag_kind(tmp_path / 'bag') == 'cloud'
    assert bag_input.count_messages(tmp_path / 'bag') == 5
    got = list(bag_input.iter_clouds(tmp_path / 'bag', '/points_raw'))
    assert [s for _, s in got] == [T0_NS + i * 100_000_000 for i in range(5)]
    for (pts, _), (want, _) in zip(got, made, strict=True):
        # padded rows (odd revolutions) are compacted: the padding bytes never become points
        assert pts.size == 64 and np.array_equal(pts['x'], want['x'])
        assert np.array_equal(pts['ring'], want['ring'])


def test_a_truncated_bag_reads_up_to_the_damage(tmp_path):
    store = make_typestore()
    # ~4 MB: several MCAP chunks; a recorder that crashed leaves no summary and no footer
    _write(tmp_path / 'bag', [_cloud(store, i, 4000, T0_NS + i * 100_000_000)[1]
                              for i in range(40)], StoragePlugin.MCAP)
    mcap = next((tmp_path / 'bag').glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size * 2 // 3])
    (tmp_path / 'bag' / 'metadata.yaml').unlink()
    got = list(bag_input.iter_clouds(tmp_path / 'bag'))
    assert 0 < len(got) < 40
    assert [s for _, s in got] == [T0_NS + i * 100_000_000 for i in range(len(got))]
    assert all(p.size == 4000 for p, _ in got)


def test_missing_or_pointless_bags_are_one_clear_error(tmp_path):
    with pytest.raises(bag_input.BagInputError, match='no such bag'):
        bag_input.bag_kind(tmp_path / 'nope')
    store = make_typestore()
    with Writer(tmp_path / 'strings', version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection('/chatter', 'std_msgs/msg/String', typestore=store)
        w.write(conn, T0_NS, store.serialize_cdr(store.types['std_msgs/msg/String'](data='hi'),
                                                 'std_msgs/msg/String'))
    with pytest.raises(bag_input.BagInputError, match=r'found: /chatter \(std_msgs/msg/String\)'):
        bag_input.bag_kind(tmp_path / 'strings')
