"""The whole perception chain over DDS: pcap -> driver -> extraction -> odometry -> tracker."""

from __future__ import annotations

import math
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from ros_cw_safety.contract import TOPIC_ODOM, TOPIC_TRACKS
from ros_cw_safety.ros.diagnostics import values_dict
from ros_harness import NodeProcess, wait_until

# fixed_site: w1 stands still at (3.0, -2.5) for 12 s, w4 at (2.0, 6.0) for 20 s (site frame
# = velodyne = odom for this fixed scanner).
STILL_WORKERS = {'w1': (3.0, -2.5), 'w4': (2.0, 6.0)}
DURATION_S = 4.0


def _worker_tracks(msg: DiagnosticArray) -> list[dict]:
    out = []
    for st in msg.status:
        v = values_dict(st)
        if v.get('class') == 'worker' and v.get('confirmed') == 'true':
            out.append(v)
    return out


def test_simulated_packets_through_the_node_chain_give_stable_worker_ids(
        tmp_path, ros_env, probe, processes) -> None:
    pcap = tmp_path / 'fixed_site.pcap'
    subprocess.run([sys.executable, '-m', 'ros_cw_safety.cli', 'sim', '--scenario', 'fixed_site',
                    '--duration', str(DURATION_S), '--pcap', str(pcap), '--fast'],
                   check=True, capture_output=True, timeout=120)
    tracks = probe.subscribe(TOPIC_TRACKS, DiagnosticArray)
    odom = probe.subscribe(TOPIC_ODOM, Odometry)
    processes.append(NodeProcess.node('tracker', ros_env, tmp_path))
    processes.append(NodeProcess.node('odometry', ros_env, tmp_path,
                                      parameters={'odometry.max_num_threads': 1}))
    processes.append(NodeProcess.node('extraction', ros_env, tmp_path))
    diags = probe.subscribe('/diagnostics', DiagnosticArray)

    def up() -> bool:
        # Every node reports health at 1 Hz once it runs: start the replay after that, so
        # that no node misses its first revolutions while it is still starting.
        names = {st.name for arr in list(diags) for st in arr.status}
        return {'tracker', 'odometry', 'extraction'} <= names

    wait_until(up, 60.0, 'tracker, odometry and extraction health')
    processes.append(NodeProcess.node('vlp16_driver', ros_env, tmp_path, parameters={
        'input': 'pcap', 'pcap_path': str(pcap), 'pcap_wait_for_subscriber_s': 20.0}))
    wait_until(lambda: len(odom) >= 5, 40.0, 'odometry from the chain')

    seen = {'n': 0, 't': time.monotonic()}

    def replay_done() -> bool:
        # The replay lasts DURATION_S: done once track lists stopped coming for a while.
        if len(tracks) != seen['n']:
            seen['n'], seen['t'] = len(tracks), time.monotonic()
        return len(tracks) >= 12 and time.monotonic() - seen['t'] > 1.5

    try:
        wait_until(replay_done, 40.0, 'track lists of the replay')
    except AssertionError as err:
        raise AssertionError(f'{err}: {len(tracks)} track lists, {len(odom)} odometry') from None
    msgs = list(tracks)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs]
    assert stamps == sorted(stamps) and all(m.header.frame_id == 'odom' for m in msgs)
    last = msgs[-10:]
    for name, (x, y) in STILL_WORKERS.items():
        ids = set()
        for m in last:
            near = [int(t['id']) for t in _worker_tracks(m)
                    if math.hypot(float(t['x_m']) - x, float(t['y_m']) - y) < 0.5]
            assert len(near) == 1, f'{name}: {len(near)} tracks near {(x, y)}'
            ids |= set(near)
        assert len(ids) == 1, f'{name} changed id: {sorted(ids)}'
