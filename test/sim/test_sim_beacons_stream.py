"""iBeacon channel statistics, advert format, and the real-time UDP stream with its dropout."""

from __future__ import annotations

import json
import socket
import threading
import time

import numpy as np
import pytest
from ros_cw_safety.sim import Simulator, load_scenario, parse_scenario
from ros_cw_safety.sim.beacons import blocking, rssi_model
from ros_cw_safety.sim.scenario import BeaconSpec
from ros_cw_safety.sim.stream import StreamOptions, run_stream
from ros_cw_safety.sim.truth import read_truth


def test_rssi_mean_path_loss_and_spread_match_the_model():
    spec = BeaconSpec(path_loss_exponent=2.0, shadowing_db=4.0, body_loss_db=8.0)
    rng = np.random.default_rng(0)
    for d in (1.0, 3.0, 10.0):
        r = rssi_model(np.full(20000, d), -63.0, spec, np.zeros(20000), rng)
        assert r.mean() == pytest.approx(-63.0 - 20.0 * np.log10(d), abs=0.1)
        assert r.std() == pytest.approx(4.0, rel=0.03)
    blocked = rssi_model(np.full(20000, 3.0), -63.0, spec, np.ones(20000), rng)
    assert blocked.mean() == pytest.approx(-63.0 - 20 * np.log10(3.0) - 8.0, abs=0.1)
    # the body blocks when the antenna is behind the worker, not in front
    assert blocking(0.0, np.zeros(2), np.array([5.0, 0.0])) == 0.0
    assert blocking(0.0, np.zeros(2), np.array([-5.0, 0.0])) == 1.0


def test_simulated_adverts_follow_the_path_loss_of_the_true_distance():
    sim = Simulator(load_scenario('fixed_site'))
    ads = sim.advertisements(0.0, 60.0)
    by_addr = {}
    for a in ads:
        by_addr.setdefault(a['address'], []).append(a)
    assert len(by_addr) == 8  # four tagged workers, two tags each (config/workers.yaml)
    for items in by_addr.values():
        rate = len(items) / 60.0
        assert 0.75 <= rate <= 1.0  # ~1 Hz with 10 % losses
        md = bytes.fromhex(items[0]['manufacturer_data']['76'])
        assert md[:2] == b'\x02\x15' and len(md) == 23
        assert int.from_bytes(md[22:23], 'big', signed=True) == items[0]['tx_power']
    w4 = by_addr['C0:FF:EE:00:00:04']
    assert w4[0]['tx_power'] == -61  # registry calibration of w4's first beacon
    assert by_addr['C0:FF:EE:00:01:04'][0]['tx_power'] == -63  # his second: the default
    # a worker's two tags advertise on their own: no common instants
    t1 = {a['stamp_ns'] // 50_000_000 for a in by_addr['C0:FF:EE:00:00:01']}
    t2 = {a['stamp_ns'] // 50_000_000 for a in by_addr['C0:FF:EE:00:01:01']}
    assert len(t1 & t2) < 0.2 * len(t1)


def test_the_body_shadows_the_pocket_tag_on_the_side_away_from_the_receiver():
    # w1 stands 5 m from the receiver, facing +y: the receiver is on his left.
    text = """\
name: side_on
duration_s: 200.0
sensor: {mount: fixed, height_m: 1.3}
beacons: {receiver: {x: 0.0, y: 0.0, z: 1.3}, loss_probability: 0.0}
workers:
  - {id: w1, worker_id: w1, path: [{x: 5.0, y: 0.0}, {wait_s: 200.0, face_deg: 90.0}]}
"""
    sim = Simulator(parse_scenario(text, 'side_on.yaml'))
    left, right = sim.worker_tags['w1']
    assert (left.pocket, right.pocket) == ('left', 'right')
    ads = sim.advertisements(0.0, 200.0)
    rssi = {tag.address: np.mean([a['rssi'] for a in ads if a['address'] == tag.address])
            for tag in (left, right)}
    # the left tag is in plain view, the right one behind the body (8 dB body loss)
    assert rssi[left.address] - rssi[right.address] == pytest.approx(8.0, abs=1.5)


def test_a_real_time_udp_stream_runs_at_sensor_rate_and_falls_silent_in_the_dropout(tmp_path):
    text = """\
name: drop
duration_s: 1.6
sensor: {mount: fixed, height_m: 1.3}
dropouts: [{start_s: 0.6, duration_s: 0.5}]
workers:
  - {id: w1, worker_id: w1, path: [{x: 3.0, y: 0.0}]}
"""
    scn = parse_scenario(text, 'drop.yaml')
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(('127.0.0.1', 0))
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    rx.settimeout(2.0)  # longer than the dropout
    port = rx.getsockname()[1]
    got = []

    def receive():
        while True:
            try:
                data = rx.recv(2048)
            except TimeoutError:
                return
            got.append((time.time_ns(), data))

    th = threading.Thread(target=receive)
    th.start()
    sim = Simulator(scn)
    stats = run_stream(sim, StreamOptions(duration_s=1.6, udp=f'127.0.0.1:{port}',
                                          truth=str(tmp_path / 't.jsonl')))
    th.join()
    rx.close()
    assert len(got) == stats.packets > 0
    arrive = np.array([g[0] for g in got])
    t = (arrive - stats.t0_ns) / 1e9
    # ~754 packets/s outside the dropout, nothing inside it
    assert np.sum((t > 0.65) & (t < 1.1)) == 0
    live = np.sum(t < 0.6)
    assert live == pytest.approx(0.6 * 754, rel=0.1)
    # packet timestamps are the host time of their first firing (us past the hour)
    us = np.array([int.from_bytes(g[1][1200:1204], 'little') for g in got])
    lag_us = (arrive // 1000) % 3_600_000_000 - us
    assert np.median(lag_us) < 20_000  # sent right after the last firing (1.3 ms) + jitter
    revs, events = read_truth(tmp_path / 't.jsonl')
    assert [e for e in events if e['event'] == 'lidar_dropout'][0]['start_ns'] == (
        stats.t0_ns + 600_000_000)
    assert not [r for r in revs if 7 <= r['revolution'] <= 10 and r['lidar_active']]
    assert json.dumps(revs[0])
