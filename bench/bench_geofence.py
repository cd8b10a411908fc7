"""
Geofence benchmarks: the core's time per revolution, and the node's reaction time over DDS.

    .venv/bin/python bench/bench_geofence.py core [--agents 8] [--seconds 60]
    .venv/bin/python bench/bench_geofence.py dds [--entries 20]

``core``: a backhoe swinging through dig cycles with N workers walking about; reports the
step time (all agents against the swept motion area, bucket, zones) per revolution.
``dds``: a real geofence process in a private domain fed at 10 Hz; a worker steps into the
motion area N times; reports input published -> DANGER received, and points stopped -> FAULT
received (which includes the 0.3 s staleness limit by design).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _pct(xs: list[float], p: float) -> float:
    return float(np.percentile(np.asarray(xs), p)) if xs else math.nan


def bench_core(n_agents: int, seconds: float) -> None:
    from ros_cw_safety.zones.alerts import Bucket, GeofenceEngine
    from ros_cw_safety.zones.config import GeofenceConfig
    from ros_cw_safety.zones.framework import Agent
    from ros_cw_safety.zones.geometry import MachinePose
    from ros_cw_safety.zones.site_file import load_site

    site = load_site(ROOT / 'config' / 'zones.yaml')
    engine = GeofenceEngine(GeofenceConfig(), site)
    rng = np.random.default_rng(0)
    pos = rng.uniform(-15, 15, (n_agents, 2))
    vel = rng.normal(0, 0.8, (n_agents, 2))
    times = []
    rev = 100_000_000
    for k in range(int(seconds * 10)):
        t = k * rev
        yaw = 1.2 * math.sin(2 * math.pi * k / 150.0)  # 15 s dig cycle, +-70 deg swing
        reach = 5.5 + 1.5 * math.sin(2 * math.pi * k / 50.0)
        pose = MachinePose(0.0, 0.0, yaw)
        bucket = Bucket(reach * math.cos(yaw), reach * math.sin(yaw), 0.5, 0.0, t)
        pos += vel * 0.1
        bounce = np.abs(pos) > 15
        vel[bounce] *= -1
        agents = [Agent(i, float(x), float(y), float(vx), float(vy))
                  for i, ((x, y), (vx, vy)) in enumerate(zip(pos, vel, strict=True))]
        # CPU time of this process: the wall clock on a shared machine measures the neighbours.
        t0 = time.thread_time()
        engine.step(t, pose, agents, bucket)
        times.append((time.thread_time() - t0) * 1e3)
    warm = times[50:]
    print(f'core: {len(warm)} revolutions, {n_agents} agents, 30 s swept history: '
          f'CPU mean {statistics.mean(warm):.2f} ms, p95 {_pct(warm, 95):.2f} ms, '
          f'max {max(warm):.2f} ms per revolution')


def bench_dds(entries: int) -> None:
    sys.path[:0] = [str(ROOT / 'test'), str(ROOT / 'test' / 'zones')]
    import os

    import yaml
    from diagnostic_msgs.msg import DiagnosticArray
    from geofence_feed import Feed
    from ros_cw_safety import contract as c
    from ros_cw_safety.ros.diagnostics import values_dict
    from ros_cw_safety.rosenv import ros_environment
    from ros_harness import NodeProcess, RosProbe, allocate_domain, wait_until

    dom, lock = allocate_domain()
    env = ros_environment(dom, 'localhost')
    os.environ.update(env)
    env['PYTHONPATH'] = str(ROOT)
    tmp = Path(tempfile.mkdtemp(prefix='bench_geofence_'))
    zfile = tmp / 'zones.yaml'
    zfile.write_text(yaml.safe_dump({'zones': [], 'derived': {'motion_area': True}}))
    node = NodeProcess.node('geofence', env, tmp, parameters={
        'zones_file': str(zfile), 'transgression_log': '', 'machine.sensor_offset_x_m': 0.0,
        'machine.sensor_offset_y_m': 0.0, 'machine.max_reach_m': 5.0})
    probe = RosProbe(dom)
    alerts = probe.subscribe(c.TOPIC_ALERTS, DiagnosticArray)
    feed = Feed(probe)
    feed.workers[1] = (15.0, 0.0)
    try:
        probe.wait_for_subscribers(feed.pubs['tracks'], timeout_s=20.0)
        feed.start()

        def level_after(n0: int, want: str):
            for i in range(n0, len(alerts)):
                if values_dict(alerts[i].status[0])['level'] == want:
                    return i + 1
            return None

        wait_until(lambda: level_after(0, 'CLEAR'), 15.0, 'CLEAR')
        reaction = []
        for _ in range(entries):
            n0 = len(alerts)
            feed.move(1, 3.0, 1.0)
            t_in = feed.changed_at[1]
            i = wait_until(lambda n0=n0: level_after(n0, 'DANGER'), 5.0, 'DANGER') - 1
            reaction.append(probe.receive_times[c.TOPIC_ALERTS][i] - t_in)
            n1 = len(alerts)
            feed.move(1, 15.0, 0.0)
            wait_until(lambda n1=n1: level_after(n1, 'CLEAR'), 5.0, 'CLEAR')
        faults = []
        for _ in range(5):
            n2 = len(alerts)
            feed.send['points'] = False
            t_stop = time.monotonic()  # the last cloud went out <= 0.1 s before this
            i = wait_until(lambda n2=n2: level_after(n2, 'FAULT'), 5.0, 'FAULT') - 1
            faults.append(probe.receive_times[c.TOPIC_ALERTS][i] - t_stop)
            feed.send['points'] = True
            n3 = len(alerts)
            wait_until(lambda n3=n3: level_after(n3, 'CLEAR'), 5.0, 'recovery')
        ms = [r * 1e3 for r in reaction]
        print(f'dds: {entries} entries, input published -> DANGER received: '
              f'p50 {_pct(ms, 50):.1f} ms, p95 {_pct(ms, 95):.1f} ms, max {max(ms):.1f} ms')
        fm = [f * 1e3 for f in faults]
        print(f'dds: points stopped -> FAULT received (limit 300 ms + check 50 ms): '
              f'p50 {_pct(fm, 50):.0f} ms, max {max(fm):.0f} ms')
    finally:
        feed.stop()
        probe.close()
        node.stop()
        lock.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='what', required=True)
    core = sub.add_parser('core')
    core.add_argument('--agents', type=int, default=8)
    core.add_argument('--seconds', type=float, default=60.0)
    dds = sub.add_parser('dds')
    dds.add_argument('--entries', type=int, default=20)
    args = ap.parse_args()
    if args.what == 'core':
        bench_core(args.agents, args.seconds)
    else:
        bench_dds(args.entries)
    return 0


if __name__ == '__main__':
    sys.exit(main())
