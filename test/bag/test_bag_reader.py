"""Reading rosbag2 (sqlite3, MCAP), velodyne_msgs typestore, and damaged bags."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from bag_testdata import write_points_bag
from ros_cw_safety.bag.reader import VELODYNE_SCAN, make_typestore, open_bag
from ros_cw_safety.errors import BagCorruptError, BagNotFoundError

NEBULA = 'vlp16_dual_nebula'


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    for f in dst.iterdir():
        f.chmod(0o644)
    return dst


def test_nebula_bag_without_definitions_decodes_with_builtin_velodyne_types(shared_data):
    with open_bag(shared_data / NEBULA) as bag:
        assert bag.storage == 'sqlite3'
        assert bag.topics['/velodyne_packets'].msgtype == VELODYNE_SCAN
        store = make_typestore(bag)
        scans = [store.deserialize_cdr(d, VELODYNE_SCAN) for _, _, d in bag.messages()]
    assert [len(s.packets) for s in scans] == [151, 151, 151, 150]
    assert all(np.asarray(p.data).size == 1206 for s in scans for p in s.packets)
    assert scans[0].packets[0].data[0] == 0xFF and scans[0].packets[0].data[1] == 0xEE


def test_mcap_and_sqlite3_bags_give_the_same_messages(tmp_path):
    a = write_points_bag(tmp_path / 'a', 5, 'mcap')
    b = write_points_bag(tmp_path / 'b', 5, 'sqlite3')
    assert a == b
    with open_bag(tmp_path / 'a') as ma, open_bag(tmp_path / 'b') as sb:
        assert (ma.storage, sb.storage) == ('mcap', 'sqlite3')
        got_a, got_b = list(ma.messages()), list(sb.messages())
    # CDR alignment padding is not initialised by the serializer: compare decoded messages.
    store = make_typestore()
    assert [m[:2] for m in got_a] == [m[:2] for m in got_b]
    for (_, _, da), (_, _, db) in zip(got_a, got_b, strict=False):
        ca = store.deserialize_cdr(da, 'sensor_msgs/msg/PointCloud2')
        cb = store.deserialize_cdr(db, 'sensor_msgs/msg/PointCloud2')
        assert ca.header.stamp == cb.header.stamp
        assert np.array_equal(ca.data, cb.data)
        assert 'PointField[] fields' in ma.topics['/velodyne_points'].msgdef.data


def test_a_single_storage_file_opens_without_its_directory(tmp_path):
    write_points_bag(tmp_path / 'a', 3, 'mcap')
    with open_bag(tmp_path / 'a' / 'a_0.mcap') as bag:
        assert bag.message_count == 3 and not bag.salvaged


def test_missing_bag_names_the_path(tmp_path):
    with pytest.raises(BagNotFoundError, match='no such bag'):
        open_bag(tmp_path / 'nope')


def test_directory_without_storage_files_is_not_a_bag(tmp_path):
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagNotFoundError, match='no rosbag2 storage file'):
        open_bag(tmp_path / 'empty')


def test_garbage_storage_file_is_reported_corrupt(tmp_path):
    bag = tmp_path / 'junk'
    bag.mkdir()
    (bag / 'junk_0.db3').write_bytes(np.random.default_rng(0).bytes(50_000))
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 5')
    with pytest.raises(BagCorruptError, match='corrupt bag, nothing readable'):
        open_bag(bag)


def test_truncated_sqlite3_bag_reads_up_to_the_damage(shared_data, tmp_path):
    bag_dir = _copy(shared_data / NEBULA, tmp_path / 'cut')
    db = next(bag_dir.glob('*.db3'))
    with open(db, 'r+b') as fh:
        fh.truncate(db.stat().st_size * 6 // 10)
    with open_bag(bag_dir) as bag:
        assert bag.salvaged
        got = list(bag.messages())
        assert 1 <= len(got) < 4
        assert bag.damage is not None and 'damaged' in bag.damage
    with open_bag(shared_data / NEBULA) as full:
        assert got == list(full.messages())[:len(got)]


def test_mcap_of_a_crashed_recorder_reads_every_complete_chunk(tmp_path):
    write_points_bag(tmp_path / 'full', 40, 'mcap', n_points=4000)  # ~4 MB: several chunks
    f = tmp_path / 'full' / 'full_0.mcap'
    with open_bag(tmp_path / 'full') as full:
        expected = list(full.messages())
    crashed = tmp_path / 'crashed'
    crashed.mkdir()
    data = f.read_bytes()
    (crashed / 'crashed_0.mcap').write_bytes(data[:len(data) * 2 // 3])  # no summary, no footer
    with open_bag(crashed) as bag:  # and no metadata.yaml
        assert bag.salvaged and bag.storage == 'mcap'
        got = list(bag.messages())
    assert 0 < len(got) < len(expected)
    assert got == expected[:len(got)]


def test_corrupt_chunk_in_the_middle_ends_the_stream_with_damage(tmp_path):
    write_points_bag(tmp_path / 'b', 40, 'mcap', n_points=4000)
    f = tmp_path / 'b' / 'b_0.mcap'
    data = bytearray(f.read_bytes())
    chunks, pos = [], 8
    while pos + 9 <= len(data) and data[pos] != 0x02:
        op, length = struct.unpack_from('<BQ', data, pos)
        if op == 0x06:
            chunks.append(pos)
        pos += 9 + length
    assert len(chunks) >= 3
    mid = chunks[len(chunks) // 2]
    data[mid + 9:mid + 9 + 40] = b'\xff' * 40  # the chunk's header: times, sizes, compression
    f.write_bytes(bytes(data))
    with open_bag(tmp_path / 'b') as bag:
        got = list(bag.messages())
        assert bag.damage is not None
    assert 0 < len(got) < 40
