"""
Replay throughput: revolutions per second published by ``cw-safety replay --fast`` and received
in another process (issue 9; goal >= 10x real time for a points bag).

Two bags are built in a temporary folder from the real recording ../shared/data/vlp16_dual_nebula:

- points: its four revolutions decoded by the driver's core, repeated to ``--revolutions``
  PointCloud2 messages 100 ms apart (MCAP), optionally padded to ``--points`` points each;
- packets: its four VelodyneScan messages repeated the same way (MCAP), so the replay decodes
  every revolution through the driver's core while it plays.

Each is replayed as fast as possible (with /clock) into a subscriber in this process, over the
project's Fast DDS profile in a private domain. Reported: revolutions received, wall time from
first to last, revolutions/s and the multiple of real time (10 revolutions/s).

    .venv/bin/python bench/bench_replay.py [--revolutions 300] [--points 0] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'test'))
NEBULA = REPO.parent / 'shared' / 'data' / 'vlp16_dual_nebula'
REV_NS = 100_000_000


def build_bags(folder: Path, n: int, n_points: int) -> tuple[Path, Path, int]:
    """The points bag and the packets bag; returns them and the points per revolution."""
    from rclpy.serialization import serialize_message
    from ros_cw_safety.bag.reader import VELODYNE_SCAN, make_typestore, open_bag
    from ros_cw_safety.bag.velodyne_scan import ScanToRevolutions
    from ros_cw_safety.bag.writer import BagWriter
    from ros_cw_safety.ros.pointcloud2 import to_msg
    from std_msgs.msg import Header

    with open_bag(NEBULA) as bag:
        store = make_typestore(bag)
        scans = [d for _, _, d in bag.messages()]
    dec = ScanToRevolutions(store)
    revs = [r for d in scans for r in dec.push(d)]
    clouds = []
    for r in revs:
        pts = r.points
        if n_points > pts.size:
            pts = np.resize(pts, n_points)  # repeat the real points up to the asked size
        clouds.append(pts)
    t0 = 1_700_000_000_000_000_000
    points_bag = folder / 'points'
    w = BagWriter(points_bag, typestore=store)
    h = w.add_topic('/velodyne_points', 'sensor_msgs/msg/PointCloud2')
    for i in range(n):
        stamp = t0 + i * REV_NS
        header = Header(frame_id='velodyne')
        header.stamp.sec, header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        w.write(h, stamp, serialize_message(to_msg(clouds[i % len(clouds)], header)))
    w.close()
    packets_bag = folder / 'packets'
    w = BagWriter(packets_bag, typestore=store)
    h = w.add_topic('/velodyne_packets', VELODYNE_SCAN)
    decoded = [store.deserialize_cdr(d, VELODYNE_SCAN) for d in scans]
    for i in range(n):
        # The same scans again, moved on in time: packet stamps and the packets' own
        # microseconds-past-the-hour advance by 0.4 s per repetition, so the driver's core sees
        # one continuous rotation.
        rep, k = divmod(i, len(decoded))
        scan = decoded[k]
        shift_us = rep * len(decoded) * REV_NS // 1000
        packets = []
        for pkt in scan.packets:
            data = np.array(pkt.data, np.uint8)
            tus = (int(data[1200:1204].view('<u4')[0]) + shift_us) % 3_600_000_000
            data[1200:1204] = np.frombuffer(np.uint32(tus).tobytes(), np.uint8)
            ns = pkt.stamp.sec * 1_000_000_000 + pkt.stamp.nanosec + shift_us * 1000
            stamp = type(pkt.stamp)(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            packets.append(type(pkt)(stamp=stamp, data=data))
        moved = type(scan)(header=scan.header, packets=packets)
        w.write(h, t0 + i * REV_NS, store.serialize_cdr(moved, VELODYNE_SCAN))
    w.close()
    return points_bag, packets_bag, int(clouds[0].size)


def measure(bag: Path, expected: int, env: dict[str, str], timeout_s: float) -> dict:
    """Replay ``bag`` --fast and count what a subscriber in this process receives."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import PointCloud2

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('bench_replay_rx', context=ctx)
    times: list[float] = []
    sizes: list[int] = []

    def cb(data: bytes) -> None:
        times.append(time.monotonic())
        sizes.append(len(data))

    node.create_subscription(PointCloud2, '/velodyne_points', cb, QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE),
        raw=True)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    t_start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, '-m', 'ros_cw_safety.cli', 'replay', str(bag), '--fast',
         '--wait-for-subscribers', '10', '-q'],
        env=env, cwd=str(REPO), capture_output=True, text=True, timeout=timeout_s)
    deadline = time.monotonic() + 5.0
    while len(times) < expected and time.monotonic() < deadline:
        time.sleep(0.01)
    ex.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    n = len(times)
    span = times[-1] - times[0] if n > 1 else float('nan')
    rate = (n - 1) / span if n > 1 else 0.0
    return {
        'bag': bag.name, 'expected': expected, 'received': n,
        'replay_exit_code': proc.returncode, 'replay_process_s': time.monotonic() - t_start,
        'first_to_last_s': span, 'revolutions_per_s': rate,
        'x_real_time': rate * REV_NS * 1e-9, 'mean_message_bytes': float(np.mean(sizes or [0])),
        'stderr': proc.stderr.strip()[-500:],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--revolutions', type=int, default=300)
    parser.add_argument('--points', type=int, default=0,
                        help='points per revolution in the points bag (0: the real ~14.8k)')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()

    from ros_cw_safety.rosenv import ros_environment
    from ros_harness import allocate_domain

    domain, lock = allocate_domain()
    env = ros_environment(domain, 'localhost')
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(REPO), env.get('PYTHONPATH')]))
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION',
                'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        os.environ[key] = env[key]
    results = []
    with tempfile.TemporaryDirectory(prefix='bench_replay_') as tmp:
        points_bag, packets_bag, n_pts = build_bags(Path(tmp), args.revolutions, args.points)
        for bag in (points_bag, packets_bag):
            r = measure(bag, args.revolutions, env, timeout_s=300)
            r['points_per_revolution'] = n_pts
            results.append(r)
    lock.close()
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for r in results:
            print(f"{r['bag']:8s} {r['received']}/{r['expected']} revolutions of ~"
                  f"{r['mean_message_bytes'] / 1e6:.2f} MB, {r['first_to_last_s']:.2f} s first to "
                  f"last: {r['revolutions_per_s']:.1f} rev/s = x{r['x_real_time']:.1f} real time "
                  f"(replay exit {r['replay_exit_code']})")
    ok = all(r['received'] == r['expected'] for r in results)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
