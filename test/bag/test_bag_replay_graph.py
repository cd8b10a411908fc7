"""cw-safety replay as a real process into a private ROS domain."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from bag_testdata import write_points_bag
from rclpy.serialization import deserialize_message
from ros_cw_safety.bag.reader import open_bag
from ros_cw_safety.points import POINT_DTYPE
from ros_cw_safety.ros.pointcloud2 import from_msg
from ros_harness import REPO, NodeProcess, wait_until
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

HERE = Path(__file__).resolve().parent


def _replay(bag: Path, env: dict, tmp_path: Path, *extra: str, name: str = 'replay'):
    argv = [sys.executable, '-m', 'ros_cw_safety.cli', 'replay', str(bag),
            '--wait-for-subscribers', '10', *extra]
    return NodeProcess(argv, env, tmp_path / f'{name}.log', name=name)


def test_nebula_packets_replay_as_four_revolutions_on_velodyne_points(
        shared_data, ros_env, probe, processes, tmp_path):
    clouds = probe.subscribe('/velodyne_points', PointCloud2)
    proc = _replay(shared_data / 'vlp16_dual_nebula', ros_env, tmp_path)
    processes.append(proc)
    assert proc.wait_exit(30) == 0, proc.output()
    wait_until(lambda: len(clouds) >= 4, 5.0, 'four revolutions')
    assert len(clouds) == 4, proc.output()
    stamps = [c.header.stamp.sec * 1_000_000_000 + c.header.stamp.nanosec for c in clouds]
    assert np.allclose(np.diff(stamps) * 1e-9, 0.1, atol=0.005)  # 600 rpm
    assert stamps[0] // 1_000_000_000 == 1673400471  # the recording's time, not now
    for c in clouds:
        pts = from_msg(c)
        assert c.header.frame_id == 'velodyne'
        assert pts.dtype.names == POINT_DTYPE.names and c.point_step == POINT_DTYPE.itemsize
        assert 14_000 < pts.size < 16_000  # dual return, 0.5-15 m indoor scene
        rng = np.hypot(pts['x'], pts['y'])
        rings = set(np.unique(pts['ring']).tolist())
        assert rng.max() < 20 and rings <= set(range(16)) and len(rings) >= 14
        assert 0 <= pts['time'].min() and pts['time'].max() < 0.11


def test_mcap_and_sqlite3_points_bags_replay_the_recorded_messages(
        ros_env, probe, processes, tmp_path):
    raw = probe.subscribe('/velodyne_points', PointCloud2, raw=True)
    for storage in ('mcap', 'sqlite3'):
        raw.clear()
        bag = tmp_path / storage
        write_points_bag(bag, 10, storage)
        with open_bag(bag) as b:
            recorded = [d for _, _, d in b.messages()]
        proc = _replay(bag, ros_env, tmp_path, '--fast', '-q', name=f'replay_{storage}')
        processes.append(proc)
        assert proc.wait_exit(30) == 0, proc.output()
        wait_until(lambda: len(raw) >= 10, 5.0, f'10 clouds from {storage}')
        got = [bytes(m) for m in raw]
        assert len(got) == len(recorded)
        # Same messages in the same order (CDR padding bytes and the DDS payload's trailing
        # alignment are not part of the message).
        for g, r in zip(got, recorded, strict=False):
            mg, mr = deserialize_message(g, PointCloud2), deserialize_message(r, PointCloud2)
            assert mg.header == mr.header and mg.fields == mr.fields
            assert bytes(mg.data) == bytes(mr.data)


def test_clock_drives_a_sim_time_node(ros_env, probe, processes, tmp_path):
    echoes = probe.subscribe('/clock_echo', String)
    node = NodeProcess([sys.executable, str(HERE / 'bag_clock_echo_node.py'), '--ros-args',
                        '-p', 'use_sim_time:=true'], ros_env, tmp_path / 'echo.log', 'echo')
    processes.append(node)
    # The echo node's publisher must be matched with the probe before the short bag plays.
    wait_until(lambda: probe.node.count_publishers('/clock_echo') >= 1, 15.0, 'echo node')
    bag = tmp_path / 'pts'
    sent = write_points_bag(bag, 15, 'mcap')
    proc = _replay(bag, ros_env, tmp_path, '-q')
    processes.append(proc)
    assert proc.wait_exit(30) == 0, proc.output()
    wait_until(lambda: len(echoes) >= 12, 5.0, 'clock echoes')
    bag_time = {stamp: bag_ns for bag_ns, stamp in sent}
    for e in echoes:
        now_ns, stamp = map(int, e.data.split())
        # The node's clock is the bag's /clock: within a few ticks of the message's bag time.
        assert abs(now_ns - bag_time[stamp]) < 50_000_000, (now_ns, bag_time[stamp])


def _cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'ros_cw_safety.cli', 'replay', *args],
                          capture_output=True, text=True, cwd=str(REPO), env=env, timeout=60)


def test_missing_and_corrupt_bags_give_one_clear_error_line(tmp_path):
    res = _cli(str(tmp_path / 'nope'))
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        f'cw-safety replay: error: {tmp_path / "nope"}: no such bag (directory or .mcap/.db3 '
        f'file)']
    junk = tmp_path / 'junk'
    junk.mkdir()
    (junk / 'junk_0.mcap').write_bytes(b'\x89MCAP0\r\n' + bytes(100))
    res = _cli(str(junk))
    assert res.returncode == 2 and 'Traceback' not in res.stderr
    assert 'corrupt bag, nothing readable' in res.stderr


def test_truncated_bag_replays_up_to_the_damage_then_says_so(
        shared_data, ros_env, probe, processes, tmp_path):
    clouds = probe.subscribe('/velodyne_points', PointCloud2)
    cut = tmp_path / 'cut'
    shutil.copytree(shared_data / 'vlp16_dual_nebula', cut)
    db = next(cut.glob('*.db3'))
    db.chmod(0o644)
    with open(db, 'r+b') as fh:
        fh.truncate(db.stat().st_size * 6 // 10)
    proc = _replay(cut, ros_env, tmp_path)
    processes.append(proc)
    assert proc.wait_exit(30) == 1
    out = proc.output()
    assert 'is damaged, replaying what is readable' in out
    assert 'replayed up to the damage' in out and 'Traceback' not in out
    wait_until(lambda: len(clouds) >= 1, 5.0, 'revolutions before the damage')
