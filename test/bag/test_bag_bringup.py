"""config/replay.yaml: the bring-up runs a replay instead of the driver and the BLE scanner."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import yaml
from ros_cw_safety.bringup.config import load_bringup
from ros_harness import REPO, NodeProcess, wait_until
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
    # The replay waits for the stand-in node's subscription, which it makes only once the probe
    # hears its echo publisher (the probe does not subscribe to the clouds itself, or the replay
    # could start before the stand-in is there); the delay covers the reverse match.
    replay['command'][replay['command'].index('--wait-for-subscribers') + 1] = '30'
    replay['command'][replay['command'].index('--delay') + 1] = '2.0'
    # The graph's own nodes are other issues'; a sim-time node stands in for them here.
    data['nodes'] = {'replay': replay, 'clock_echo': {'module': 'bag_clock_echo_node'}}
    cfg_file = tmp_path / 'replay.yaml'
    cfg_file.write_text(yaml.safe_dump(data))
    echoes = probe.subscribe('/clock_echo', String)
    env = dict(ros_env, PYTHONPATH=f'{HERE}:{ros_env["PYTHONPATH"]}')
    bringup = NodeProcess([sys.executable, '-m', 'ros_cw_safety.cli', 'bringup', '--config',
                           str(cfg_file), '--domain-id', str(ros_domain), '--no-report'],
                          env, tmp_path / 'bringup.log', 'bringup')
    processes.append(bringup)
    assert bringup.wait_exit(60) == 0, bringup.output()
    wait_until(lambda: len(echoes) >= 4, 10.0, 'an echo of each revolution')
    assert len(echoes) == 4  # the bag's four revolutions, each once
    now_ns, stamps = np.array([[int(v) for v in e.data.split()] for e in echoes]).T
    assert np.all(np.abs(now_ns - stamps) < 300_000_000)  # the node's clock is the bag's time
    assert np.all(np.diff(stamps) > 0)
