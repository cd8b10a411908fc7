"""Recording: split MCAP files, embedded definitions, counted losses, record -> replay."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_cw_safety.bag.reader import make_typestore, open_bag
from ros_cw_safety.bag.record import RecordingSession
from ros_cw_safety.bag.writer import BagWriter, SplitPolicy
from ros_cw_safety.errors import BagError
from ros_cw_safety.ros.diagnostics import make_status
from ros_harness import NodeProcess, wait_until
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import PointCloud2

STRING = 'std_msgs/msg/String'


def _write_strings(path: Path, n: int, split: SplitPolicy) -> BagWriter:
    store = make_typestore()
    w = BagWriter(path, split=split, typestore=store)
    h = w.add_topic('/chatter', STRING)
    for i in range(n):
        w.write(h, 1_000_000_000 + i * 10_000_000,
                store.serialize_cdr(store.types[STRING](data=f'message {i:04d} ' * 8), STRING))
    w.close()
    return w


def test_split_by_size_gives_self_contained_files(tmp_path):
    w = _write_strings(tmp_path / 'bag', 300, SplitPolicy(max_bytes=8_000))
    assert len(w.files) >= 3
    total = 0
    for f in w.files:
        assert f.stat().st_size < 8_000 * 1.5  # the limit, plus the summary and indexes
        with Reader(f) as r:  # each file alone, as any MCAP tool would open it
            conn = r.connections[0]
            assert conn.msgtype == STRING and conn.msgdef.data.strip() == 'string data'
            total += sum(1 for _ in r.messages())
    assert total == 300
    with open_bag(tmp_path / 'bag') as bag:
        stamps = [s for _, s, _ in bag.messages()]
    assert stamps == sorted(stamps) and len(stamps) == 300 and not bag.salvaged


def test_split_by_duration_cuts_on_bag_time(tmp_path):
    w = _write_strings(tmp_path / 'bag', 100, SplitPolicy(max_duration_s=0.25))
    assert len(w.files) == 4  # 1.0 s of messages, a file per 0.25 s
    with Reader(tmp_path / 'bag') as r:  # rosbags' own reader takes the split bag
        assert r.message_count == 100


def test_writer_never_overwrites_a_bag(tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path / 'bag')


class _SlowWriter:
    """A BagWriter stand-in whose disk is stuck until released."""

    def __init__(self, path: Path) -> None:
        self.path, self.files = path, []
        self.release = threading.Event()
        self.written = 0

    def add_topic(self, name, msgtype, offered_qos=()) -> int:
        return 0

    def write(self, handle, stamp_ns, data) -> None:
        self.release.wait(5.0)
        self.written += 1

    def close(self) -> None:
        pass


def test_messages_that_do_not_fit_the_queue_are_counted_not_silently_dropped(tmp_path):
    writer = _SlowWriter(tmp_path)
    session = RecordingSession(writer, max_queue_bytes=10_000)  # type: ignore[arg-type]
    h = session.add_topic('/velodyne_points', 'sensor_msgs/msg/PointCloud2')
    accepted = sum(session.offer(h, i, bytes(1000)) for i in range(50))
    writer.release.set()
    summary = session.close()
    c = summary.topics[0]
    assert c.received == 50 and c.dropped_queue == 50 - accepted > 0
    assert c.written == writer.written == accepted
    assert summary.lost == c.dropped_queue
    assert any('LOST' in line for line in summary.lines())


def _cloud(i: int, stamp_ns: int) -> PointCloud2:
    from bag_testdata import revolution_points
    from builtin_interfaces.msg import Time
    from ros_cw_safety.ros.pointcloud2 import to_msg
    from std_msgs.msg import Header

    return to_msg(revolution_points(i, 500), Header(
        frame_id='velodyne', stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)))


def _alert(i: int, stamp_ns: int) -> DiagnosticArray:
    from builtin_interfaces.msg import Time

    arr = DiagnosticArray()
    arr.header.stamp = Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    arr.status.append(make_status('cw_safety/overall', 2, 'DANGER',
                                  {'level': 'DANGER', 'revolution_stamp_ns': stamp_ns}))
    arr.status.append(make_status(f'agent/{i % 3}', 2, 'DANGER', {'track_id': i % 3}))
    return arr


def test_a_recorded_run_replays_with_the_same_stamps_and_ids(ros_env, probe, processes,
                                                             tmp_path):
    from ros_cw_safety.ros.diagnostics import values_dict
    from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS

    bag = tmp_path / 'run'
    rec = NodeProcess([sys.executable, '-m', 'ros_cw_safety.cli', 'record', '--topics',
                       'velodyne_points', 'alerts', '--out', str(bag)],
                      ros_env, tmp_path / 'record.log', 'record')
    processes.append(rec)
    health = probe.subscribe('/diagnostics', DiagnosticArray)

    def recorder_values() -> dict:
        for arr in reversed(list(health)):
            for st in arr.status:
                if st.hardware_id == 'recorder':
                    return values_dict(st)
        return {}

    points_pub = probe.publisher('/velodyne_points', PointCloud2, SENSOR_QOS)
    alerts_pub = probe.publisher('/alerts', DiagnosticArray, RELIABLE_QOS)
    probe.wait_for_subscribers(points_pub, 1, 15.0)
    probe.wait_for_subscribers(alerts_pub, 1, 15.0)
    # The recorder subscribes once it has discovered a publisher, so its readers know ours: a
    # best-effort cloud sent before that would be lost on the recorder's side of the match.
    wait_until(lambda: recorder_values().get('topics') == '2', 15.0, 'recorder on both topics')
    t0 = 1_690_000_000_000_000_000
    stamps = [t0 + i * 100_000_000 for i in range(20)]
    for i, s in enumerate(stamps):
        points_pub.publish(_cloud(i, s))
        alerts_pub.publish(_alert(i, s))
        time.sleep(0.02)  # pacing of a sensor stream, not a wait for a result
    wait_until(lambda: recorder_values().get('written') == '40', 15.0, 'all 40 messages written')
    rec.stop()
    out = rec.log_path.read_text()
    assert rec.proc.returncode == 0, out
    assert 'LOST' not in out

    with open_bag(bag) as b:
        assert b.storage == 'mcap'
        assert {t: b.topics[t].message_count for t in b.topics} == {
            '/velodyne_points': 20, '/alerts': 20}
        assert all(t.msgdef.data for t in b.topics.values())  # embedded definitions
        assert b.topics['/velodyne_points'].offered_qos  # the publisher's QoS, for replay

    got_alerts = probe.subscribe('/alerts', DiagnosticArray)
    # Replay offers what the recorded publisher offered (best effort for points).
    got_points = probe.subscribe('/velodyne_points', PointCloud2, SENSOR_QOS)
    play = NodeProcess([sys.executable, '-m', 'ros_cw_safety.cli', 'replay', str(bag),
                        '--wait-for-subscribers', '10', '--rate', '4', '-q'],
                       ros_env, tmp_path / 'replay.log', 'replay')
    processes.append(play)
    assert play.wait_exit(30) == 0, play.output()
    wait_until(lambda: len(got_alerts) >= 20 and len(got_points) >= 20, 5.0, 'replayed run')

    def ns(h) -> int:
        return h.stamp.sec * 10**9 + h.stamp.nanosec

    assert [ns(a.header) for a in got_alerts] == stamps
    assert [ns(p.header) for p in got_points] == stamps
    for i, a in enumerate(got_alerts):
        assert [s.name for s in a.status] == ['cw_safety/overall', f'agent/{i % 3}']
        assert values_dict(a.status[0])['revolution_stamp_ns'] == str(stamps[i])
