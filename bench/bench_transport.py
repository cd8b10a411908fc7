"""
DDS transport benchmark for whole revolutions between two processes (issue 2, item 6).

Publishes PointCloud2 revolutions of a given size at 10 Hz from one process and receives them
in another, under three set-ups: default Fast DDS transports with best-effort (sensor) QoS,
default transports with reliable QoS, and config/fastdds.xml (8 MiB shared memory + UDPv4)
with best-effort QoS. Reports drops and hop latency (receive time - header stamp, same host
clock) and the CPU and RSS of the subscriber process.

    .venv/bin/python bench/bench_transport.py [--seconds 10] [--points 27500]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np


def _publisher(n_points: int, seconds: float, reliable: bool) -> None:
    import rclpy
    from ros_cw_safety.points import empty_points
    from ros_cw_safety.ros.pointcloud2 import to_msg
    from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Header

    rclpy.init()
    node = rclpy.create_node('bench_pub')
    pub = node.create_publisher(PointCloud2, 'bench_points', RELIABLE_QOS if reliable
                                else SENSOR_QOS)
    pts = empty_points(n_points)
    pts['x'] = np.random.default_rng(0).normal(size=n_points)
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)  # let the reader's matching complete on both sides
    n = int(seconds * 10)
    t_next = time.monotonic()
    for _ in range(n):
        header = Header(frame_id='velodyne')
        header.stamp = node.get_clock().now().to_msg()
        msg = to_msg(pts, header)
        pub.publish(msg)
        t_next += 0.1
        time.sleep(max(0.0, t_next - time.monotonic()))
    time.sleep(1.0)
    print(json.dumps({'sent': n}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def _subscriber(seconds: float, reliable: bool) -> None:
    import resource

    import rclpy
    from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS
    from sensor_msgs.msg import PointCloud2

    rclpy.init()
    node = rclpy.create_node('bench_sub')
    lat = []
    sizes = []

    def cb(msg: PointCloud2) -> None:
        now = node.get_clock().now().nanoseconds
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        lat.append((now - stamp) / 1e6)
        sizes.append(len(msg.data))

    node.create_subscription(PointCloud2, 'bench_points', cb,
                             RELIABLE_QOS if reliable else SENSOR_QOS)
    t0 = time.monotonic()
    cpu0 = time.process_time()
    while time.monotonic() - t0 < seconds + 14.0:
        rclpy.spin_once(node, timeout_sec=0.05)
    cpu = time.process_time() - cpu0
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({'received': len(lat), 'latency_ms': lat, 'bytes': sizes[:1],
                      'cpu_s': cpu, 'wall_s': time.monotonic() - t0, 'rss_mb': rss_mb}),
          flush=True)
    node.destroy_node()
    rclpy.shutdown()


def _run_setup(name: str, profile: str | None, reliable: bool, points: int, seconds: float,
               domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               RMW_IMPLEMENTATION='rmw_fastrtps_cpp')
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    env.pop('FASTDDS_DEFAULT_PROFILES_FILE', None)
    if profile:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
    args = [str(points), str(seconds), '1' if reliable else '0']
    sub = subprocess.Popen([sys.executable, __file__, '--role', 'sub', *args], env=env,
                           stdout=subprocess.PIPE, text=True)
    pub = subprocess.Popen([sys.executable, __file__, '--role', 'pub', *args], env=env,
                           stdout=subprocess.PIPE, text=True)
    sent = json.loads(pub.communicate(timeout=seconds + 60)[0].strip().splitlines()[-1])['sent']
    res = json.loads(sub.communicate(timeout=seconds + 60)[0].strip().splitlines()[-1])
    lat = np.array(res['latency_ms'])
    return {
        'setup': name,
        'message_kb': round(res['bytes'][0] / 1024, 1) if res['bytes'] else None,
        'sent': sent,
        'received': res['received'],
        'dropped_pct': round(100.0 * (1 - res['received'] / sent), 1),
        'latency_p50_ms': round(float(np.percentile(lat, 50)), 2) if lat.size else None,
        'latency_p95_ms': round(float(np.percentile(lat, 95)), 2) if lat.size else None,
        'subscriber_cpu_pct': round(100.0 * res['cpu_s'] / res['wall_s'], 1),
        'subscriber_rss_mb': round(res['rss_mb'], 1),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    p.add_argument('--role', choices=('pub', 'sub'))
    p.add_argument('rest', nargs='*')
    p.add_argument('--seconds', type=float, default=10.0)
    p.add_argument('--points', type=int, default=27500,
                   help='points per revolution (27500 x 24 B = 660 KB single return)')
    a = p.parse_args()
    if a.role == 'pub':
        _publisher(int(a.rest[0]), float(a.rest[1]), a.rest[2] == '1')
        return 0
    if a.role == 'sub':
        _subscriber(float(a.rest[1]), a.rest[2] == '1')
        return 0
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from ros_cw_safety.rosenv import config_dir

    profile = str(config_dir() / 'fastdds.xml')
    rows = []
    for i, (name, prof, rel) in enumerate([
        ('default transports, best effort', None, False),
        ('default transports, reliable', None, True),
        ('config/fastdds.xml (8 MiB SHM), best effort', profile, False),
    ]):
        rows.append(_run_setup(name, prof, rel, a.points, a.seconds, 150 + i))
        print(json.dumps(rows[-1]), flush=True)
    print('\n| setup | msg KB | sent | received | dropped % | p50 ms | p95 ms | sub CPU % '
          '| sub RSS MB |')
    print('|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(f"| {r['setup']} | {r['message_kb']} | {r['sent']} | {r['received']} | "
              f"{r['dropped_pct']} | {r['latency_p50_ms']} | {r['latency_p95_ms']} | "
              f"{r['subscriber_cpu_pct']} | {r['subscriber_rss_mb']} |")
    return 0


if __name__ == '__main__':
    sys.exit(main())
