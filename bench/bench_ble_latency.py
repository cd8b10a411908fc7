"""
Sighting latency through the fake BlueZ: datagram sent -> sighting published / received.

Starts a private dbus-daemon, the fake org.bluez and the ble_scanner node (real bleak over
D-Bus), sends N advertisements and reports, per sighting, header stamp - send time (the
receive stamp's lag) and probe receive - send (end to end over DDS).
Usage: python bench/bench_ble_latency.py [--n 200] [--mode active|passive]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO / 'test'), str(REPO / 'test' / 'ble')]


def main() -> int:
    from ble_fixtures import Beacons, PrivateBus, free_udp_port, start_fake
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_cw_safety import contract
    from ros_cw_safety.ros.diagnostics import values_dict
    from ros_cw_safety.rosenv import ros_environment
    from ros_harness import NodeProcess, RosProbe, allocate_domain, wait_until

    p = argparse.ArgumentParser()
    p.add_argument('--n', type=int, default=200)
    p.add_argument('--mode', default='active', choices=('active', 'passive'))
    args = p.parse_args()
    dom, lock = allocate_domain()
    env = ros_environment(dom, 'localhost')
    import os
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                          'RMW_IMPLEMENTATION', 'FASTDDS_DEFAULT_PROFILES_FILE',
                                          'FASTRTPS_DEFAULT_PROFILES_FILE')})
    env['PYTHONPATH'] = str(REPO)
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        bus = PrivateBus(tmp_path)
        port = free_udp_port()
        procs = [start_fake(bus, port, env, tmp_path)]
        probe = RosProbe(dom)
        msgs = probe.subscribe(contract.TOPIC_SIGHTINGS, DiagnosticArray)
        scan_env = dict(env, DBUS_SYSTEM_BUS_ADDRESS=bus.address)
        procs.append(NodeProcess.node('ble_scanner', scan_env, tmp_path,
                                      parameters={'scanner.scanning_mode': args.mode}))
        beacons = Beacons(port)
        try:
            wait_until(lambda: (beacons.send(1, -70), len(msgs) > 0)[1], 20.0, 'first sighting')
            time.sleep(0.5)
            start = len(msgs)
            sent: dict[int, int] = {}
            for i in range(args.n):
                rssi = -60 - (i % 30)
                sent[i] = beacons.send(1 + i % 4, rssi)
                time.sleep(0.02)
            wait_until(lambda: len(msgs) - start >= args.n * 0.99, 10.0, 'the sightings')
            with probe._lock:
                got = list(zip(probe.messages[contract.TOPIC_SIGHTINGS][start:],
                               probe.receive_times[contract.TOPIC_SIGHTINGS][start:],
                               strict=True))
            # Match each sighting to its datagram by order (one sender, one stream).
            stamp_lag, e2e = [], []
            mono_to_wall = time.time_ns() - time.monotonic_ns()
            for i, (m, rx_mono) in enumerate(got[:args.n]):
                kv = values_dict(m.status[0])
                stamp = int(kv['stamp_ns'])
                stamp_lag.append((stamp - sent[i]) * 1e-6)
                e2e.append((rx_mono * 1e9 + mono_to_wall - sent[i]) * 1e-6)
            for name, v in (('receive stamp - send', stamp_lag), ('probe receive - send', e2e)):
                a = np.array(v)
                print(f'{args.mode} {name}: n={a.size} median={np.median(a):.2f} ms '
                      f'p95={np.percentile(a, 95):.2f} ms max={a.max():.2f} ms')
        finally:
            beacons.close()
            probe.close()
            for pr in reversed(procs):
                pr.stop()
            bus.stop()
            lock.close()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
