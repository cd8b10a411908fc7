"""KISS-ICP odometry on the construction-site simulator: a swing of the upper structure."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from ros_cw_safety.odometry import LidarOdometry, OdometryConfig
from ros_cw_safety.sim import Simulator, parse_scenario

# A site with structure around it (cabins, a container, stacks, hoarding) and the backhoe
# swinging 90 deg in 4 s (from 4 s to 8 s; peak ~35 deg/s) with the scanner on its cab.
SITE = """
name: odometry_test_swing
duration_s: 10.0
seed: 3
sensor: {mount: machine, x: 0.6, y: 0.5, height_m: 3.0, rpm: 600.0}
machine: {x: 0.0, y: 0.0, cycle: {dig_yaw_deg: -45.0, dump_yaw_deg: 45.0, period_s: 16.0}}
statics:
  - {kind: truck, id: truck, x: 0.5, y: 5.6}
  - {kind: post, id: post_1, x: -4.0, y: -7.0}
  - {kind: post, id: post_2, x: 8.0, y: -7.0}
  - {kind: box, id: cabin_1, x: -12.0, y: 6.0, yaw_deg: 20.0, size_x: 6.0, size_y: 2.5,
     size_z: 2.6}
  - {kind: box, id: cabin_2, x: -13.0, y: -6.0, yaw_deg: -15.0, size_x: 6.0, size_y: 2.5,
     size_z: 2.6}
  - {kind: box, id: container, x: 14.0, y: 9.0, yaw_deg: 35.0, size_x: 6.0, size_y: 2.4,
     size_z: 2.6}
  - {kind: box, id: stack, x: 12.0, y: -10.0, yaw_deg: 5.0, size_x: 3.0, size_y: 1.2, size_z: 1.0}
  - {kind: box, id: stack_2, x: 3.0, y: 14.0, yaw_deg: 60.0, size_x: 2.0, size_y: 1.0, size_z: 1.4}
  - {kind: box, id: hoarding_s, x: 0.0, y: -18.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_w, x: -20.0, y: 1.0, yaw_deg: 90.0, size_x: 24.0, size_y: 0.1,
     size_z: 2.0}
  - {kind: box, id: hoarding_n, x: 0.0, y: 20.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_e, x: 22.0, y: 1.0, yaw_deg: 90.0, size_x: 24.0, size_y: 0.1,
     size_z: 2.0}
workers:
  - {id: w1, worker_id: w1, height_m: 1.72, path: [{x: 8.0, y: -3.5},
     {x: 10.0, y: 3.0, speed_mps: 0.8}]}
"""


@lru_cache(maxsize=1)
def _sim() -> Simulator:
    return Simulator(parse_scenario(SITE, 'odometry_test_swing.yaml'), seed=0)


def _pose(rev) -> np.ndarray:
    p = rev.truth['sensor_pose']
    c, s = math.cos(p['yaw']), math.sin(p['yaw'])
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:3, 3] = [p['x'], p['y'], p['z']]
    return out


def _yaw_deg(m: np.ndarray) -> float:
    return math.degrees(math.atan2(m[1, 0], m[0, 0]))


def _run(first: int, last: int, cfg: OdometryConfig):
    sim = _sim()
    revs = [sim.revolution_index(k) for k in range(first, last)]
    odo = LidarOdometry(cfg)
    results = [odo.register(r.points, r.stamp_ns) for r in revs]
    ref = np.linalg.inv(_pose(revs[0]))
    return [ref @ _pose(r) for r in revs], results


def test_odometry_follows_a_90_degree_swing_on_the_simulated_site() -> None:
    truth, results = _run(36, 82, OdometryConfig(max_num_threads=1))
    assert results[0].pose == pytest.approx(np.eye(4))  # odom: the first revolution's stamp
    assert _yaw_deg(truth[-1]) == pytest.approx(90.0, abs=1.0)
    err = [_yaw_deg(np.linalg.inv(t) @ r.pose) for t, r in zip(truth, results, strict=True)]
    # Lags the swing's acceleration by up to ~1.5 deg, settles when it stops (issue target:
    # <= 1 deg after the swing; bench/bench_odometry_sim.py measures 360 deg and back).
    assert max(abs(e) for e in err) < 2.5
    assert abs(err[-1]) < 1.0
    # Poses are at revolution stamps; pose_end (KISS-ICP's) is at the revolution's last point,
    # the next revolution's stamp.
    for k in (50, 60):
        i = k - 36
        assert _yaw_deg(results[i].pose_end) - _yaw_deg(results[i].pose) == pytest.approx(
            _yaw_deg(truth[i + 1]) - _yaw_deg(truth[i]), abs=0.5)


def test_odometry_keeps_height_and_tilt_while_the_machine_travels() -> None:
    # The same site, the backhoe idle for 1 s and then travelling 6 m along +x at 1 m/s.
    travel = SITE.replace('name: odometry_test_swing', 'name: odometry_test_travel').replace(
        'machine: {x: 0.0, y: 0.0, cycle: {dig_yaw_deg: -45.0, dump_yaw_deg: 45.0, '
        'period_s: 16.0}}',
        'machine: {x: 0.0, y: 0.0, schedule: [{until_s: 1.0, mode: idle}, '
        '{until_s: 7.0, mode: travel, to: [6.0, 0.0]}]}')
    assert 'odometry_test_travel' in travel and 'schedule' in travel
    sim = Simulator(parse_scenario(travel, 'odometry_test_travel.yaml'), seed=0)
    revs = [sim.revolution_index(k) for k in range(0, 72)]
    odo = LidarOdometry(OdometryConfig(max_num_threads=1))
    results = [odo.register(r.points, r.stamp_ns) for r in revs]
    ref = np.linalg.inv(_pose(revs[0]))
    truth = [ref @ _pose(r) for r in revs]
    assert np.linalg.norm(truth[-1][:3, 3]) == pytest.approx(6.0, abs=0.1)
    err = np.linalg.inv(truth[-1]) @ results[-1].pose
    # Point-to-point ICP on thinned ground let the pitch run away on travel (2 deg and 0.5 m
    # of height after 24 m); the ground constraint holds z, roll and pitch.
    assert abs(err[2, 3]) < 0.05
    assert math.degrees(math.acos(min(1.0, err[2, 2]))) < 0.3  # tilt of the z axis
    # Along the track (measured 0.036 m after 6 m): ground at the foot of walls left in the ICP
    # source held the estimate at its prediction while the machine started (0.25 m). A bound,
    # not the target: bench/bench_odometry_sim.py measures the drift against the 1 %.
    assert np.linalg.norm(err[:2, 3]) < 0.10
