"""config/replay.yaml: the bring-up runs a replay instead of the driver and the BLE scanner."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import yaml
from ros_cw_safety.bringup.config import load_bringup
from ros_harness import REPO, NodeProcess, wait_until
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

HERE = Path(__file__).resolve().parent


def test_replay_bringup_file_replaces_the_live_inputs():
    cfg = load_bringup(REPO / 'config' / 'replay.yaml')
    names = {n.name for n in cfg.nodes}
    assert 'replay' in names and not names & {'vlp16_driver', 'ble_scanner'}
    replay = next(n for n in cfg.nodes if n.name == 'replay')
    assert replay.command[:2] == ('cw-safety', 'replay') and replay.exit_with
    assert replay.restart == 'never' and cfg.use_sim_time


def test_bringup_replays_the_nebula_bag_on_sim_time(shared_data, ros_env, ros_domain, probe,
                                                   processes, tmp_path):
    data = yaml.safe_load((REPO / 'config' / 'replay.yaml').read_text())
    replay = data['nodes']['replay']
    replay['command'][2] = str(shared_data / 'vlp16_dual_nebula')
    # The stand-in node's own publisher must reach the probe before the 0.3 s bag is over.
    replay['command'][replay['command'].index('--delay') + 1] = '3.0'
    # The graph's own nodes are other issues'; a sim-time node stands in for them here.
    data['nodes'] = {'replay': replay, 'clock_echo': {'module': 'bag_clock_echo_node'}}
    cfg_file = tmp_path / 'replay.yaml'
    cfg_file.write_text(yaml.safe_dump(data))
    clouds = probe.subscribe('/velodyne_points', PointCloud2)
    echoes = probe.subscribe('/clock_echo', String)
    env = dict(ros_env, PYTHONPATH=f'{HERE}:{ros_env["PYTHONPATH"]}')
    bringup = NodeProcess([sys.executable, '-m', 'ros_cw_safety.cli', 'bringup', '--config',
                           str(cfg_file), '--domain-id', str(ros_domain), '--no-report'],
                          env, tmp_path / 'bringup.log', 'bringup')
    processes.append(bringup)
    assert bringup.wait_exit(60) == 0, bringup.output()
    wait_until(lambda: len(clouds) >= 4 and len(echoes) >= 4, 5.0, 'revolutions and echoes')
    assert len(clouds) == 4
    for e in echoes:
        now_ns, stamp = map(int, e.data.split())
        assert abs(now_ns - stamp) < 300_000_000  # the node's clock is the bag's time
    stamps = [c.header.stamp.sec * 10**9 + c.header.stamp.nanosec for c in clouds]
    assert np.all(np.diff(stamps) > 0)
