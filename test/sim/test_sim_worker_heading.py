"""A worker on a looping path keeps facing where he walked; his front-pocket tag follows."""

from __future__ import annotations

import math

import numpy as np
from ros_cw_safety.sim import Simulator, parse_scenario
from ros_cw_safety.sim.beacons import blocking
from ros_cw_safety.sim.scene import Scene

# A fixed receiver at the origin; w1 waits at (5, 0), walks out to (10, 0) and back towards
# the receiver, and loops: every wait after the first lap starts facing the receiver.
LOOP = """\
name: loop
duration_s: 60.0
sensor: {mount: fixed, height_m: 1.3}
beacons: {receiver: {x: 0.0, y: 0.0, z: 1.0}, shadowing_db: 0.0, loss_probability: 0.0}
workers:
  - {id: w1, worker_id: w1, loop: true, path: [
      {x: 5.0, y: 0.0}, {wait_s: 6.0}, {x: 10.0, y: 0.0, speed_mps: 1.0},
      {x: 5.0, y: 0.0, speed_mps: 1.0}]}
  - {id: w2, worker_id: w2, loop: true, path: [
      {x: 0.0, y: 5.0}, {wait_s: 6.0, face_deg: 90.0}, {x: 0.0, y: 10.0, speed_mps: 1.0},
      {x: 0.0, y: 5.0, speed_mps: 1.0}]}
"""
PERIOD_S = 16.0  # 6 s wait, 5 m out, 5 m back at 1 m/s


def test_a_looping_worker_keeps_facing_the_way_he_walked_back():
    scn = parse_scenario(LOOP, 'loop.yaml')
    w1, w2 = Scene(scn).workers
    for lap in range(3):
        t = lap * PERIOD_S + 3.0  # mid-wait at the start point
        present, xy, heading, posture, speed = w1.at(t)
        assert present and speed == 0.0 and np.allclose(xy, [5.0, 0.0])
        # walked back from (10, 0) to (5, 0): facing -x, towards the receiver
        assert abs(math.remainder(heading - math.pi, 2 * math.pi)) < 1e-9, (lap, heading)
        assert blocking(heading, xy, np.zeros(2)) == 0.0
        # a stated facing is kept: w2 turns to face +y at each lap's wait
        _, xy2, h2, _, _ = w2.at(t)
        assert abs(math.remainder(h2 - math.pi / 2, 2 * math.pi)) < 1e-9
        assert blocking(h2, xy2, np.zeros(2)) == 1.0
    # walking out he faces +x (body between tag and receiver), back -x
    assert abs(w1.at(PERIOD_S + 8.0)[2]) < 1e-9
    assert abs(math.remainder(w1.at(PERIOD_S + 13.0)[2] - math.pi, 2 * math.pi)) < 1e-9


def test_a_looping_workers_tag_is_not_body_blocked_while_he_waits_facing_the_receiver():
    sim = Simulator(parse_scenario(LOOP, 'loop.yaml'))
    tag = sim.tags['w1'].address
    waits, away = [], []
    for a in sim.advertisements(0.0, 60.0):
        if a['address'] != tag:
            continue
        t = (a['stamp_ns'] - sim.stamp_ns(0.0)) * 1e-9
        _, xy, _, _, _ = sim.scene.workers[0].at(t)
        d = math.hypot(*xy, 1.0 - 1.15 * 1.75 / 1.75)  # the tag at hip height, receiver 1 m
        residual = a['rssi'] - (a['tx_power'] - 20.0 * math.log10(d))
        lap_t = t % PERIOD_S
        if 0.5 < lap_t < 5.5:
            waits.append(residual)
        elif 6.5 < lap_t < 10.5:
            away.append(residual)
    assert len(waits) >= 12 and len(away) >= 9
    # no shadowing: residuals are rounding only, and 8 dB of body loss walking away
    assert np.abs(waits).max() <= 0.6
    assert np.mean(away) < -7.0
