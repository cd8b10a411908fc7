"""Ray casting against analytic cases: plane, wall (box), cylinder (capsule), occlusion order."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from ros_cw_safety.sim import Simulator, parse_scenario
from ros_cw_safety.sim import geometry as geo

EMPTY = """\
name: empty
duration_s: 2.0
sensor: {mount: fixed, x: 0.0, y: 0.0, height_m: 1.3, range_noise_m: 0.0, miss_probability: 0.0}
"""


def rays(n=360, elev=0.0, z=1.3):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    d = np.stack([np.cos(a) * math.cos(elev), np.sin(a) * math.cos(elev),
                  np.full(n, math.sin(elev))], axis=1)
    return np.tile([0.0, 0.0, z], (n, 1)), d, a


def test_a_downward_ray_meets_the_ground_at_height_over_sine():
    o, d, _ = rays(elev=math.radians(-15.0))
    t = geo.ray_plane(o, d, 0.0)
    assert np.allclose(t, 1.3 / math.sin(math.radians(15.0)))
    assert np.all(np.isinf(geo.ray_plane(*rays(elev=0.1)[:2], 0.0)))


def test_a_wall_at_known_distance_is_hit_at_that_distance():
    o, d, a = rays()
    # wall: box face at x = 5, 10 m wide, 4 m high
    t = geo.ray_boxes(o, d, np.array([[5.1, 0.0, 2.0]]), np.array([[0.1, 5.0, 2.0]]),
                      np.array([0.0]))[:, 0]
    hit = np.isfinite(t)
    assert np.allclose(t[hit] * np.cos(a[hit]), 5.0)
    assert np.all(np.abs(np.tan(a[hit])) * 5.0 <= 5.0 + 1e-9)
    # rotated 90 deg, the same wall faces +y
    t2 = geo.ray_boxes(o, d, np.array([[0.0, 5.1, 2.0]]), np.array([[0.1, 5.0, 2.0]]),
                       np.array([math.pi / 2]))[:, 0]
    assert np.nanmin(np.where(np.isfinite(t2), t2, np.nan)) == pytest.approx(5.0, abs=0.2)


def test_a_vertical_cylinder_is_hit_at_centre_distance_minus_radius():
    o, d, a = rays(n=3600)
    r = 0.3
    t = geo.ray_capsules(o, d, np.array([[8.0, 0.0, 0.3]]), np.array([[8.0, 0.0, 1.5]]),
                         np.array([r]))[:, 0]
    hit = np.isfinite(t)
    # analytic: chord of a circle of radius r at centre distance 8
    aa = a[hit]
    exp = 8.0 * np.cos(aa) - np.sqrt(r * r - (8.0 * np.sin(aa)) ** 2)
    assert np.allclose(t[hit], exp, atol=1e-9)
    assert t[hit].min() == pytest.approx(8.0 - r)
    half_width = np.degrees(np.abs(np.remainder(aa + np.pi, 2 * np.pi) - np.pi)).max()
    assert half_width == pytest.approx(math.degrees(math.asin(r / 8.0)), abs=0.1)
    # end caps: a ray straight down onto the capsule's top
    t_top = geo.ray_capsules(np.array([[8.0, 0.0, 5.0]]), np.array([[0.0, 0.0, -1.0]]),
                             np.array([[8.0, 0.0, 0.3]]), np.array([[8.0, 0.0, 1.5]]),
                             np.array([r]))[0, 0]
    assert t_top == pytest.approx(5.0 - 1.8)


def test_the_sensor_sees_the_nearer_of_two_bodies_in_line():
    scn = parse_scenario(EMPTY, 'empty.yaml')
    sim = Simulator(scn)
    sim.add_test_body(5.0, 0.0, object_id='front')
    sim.add_test_body(8.0, 0.0, object_id='behind')
    sim.add_test_body(0.0, 8.0, object_id='side')
    rev = sim.revolution_index(0)
    objs = {o['object_id']: o for o in rev.truth['objects']}
    assert objs['front']['n_points'] > 30
    assert objs['behind']['n_points'] == 0  # wholly in the front body's shadow
    assert objs['side']['n_points'] > 10
    assert objs['behind']['visible'] is False and objs['front']['visible'] is True
    # every return on 'front' lies at its surface, none at the far one's
    front = rev.object_index == list(objs).index('front')
    rng = np.hypot(rev.points['x'][front], rev.points['y'][front])
    assert rng.min() > 5.0 - 0.2 - 1e-3 and rng.max() < 5.3


def test_a_fixed_sensor_sees_a_flat_ground_at_its_mounting_height():
    scn = parse_scenario(EMPTY, 'empty.yaml')
    rev = Simulator(scn).revolution_index(0)
    z = rev.points['z']
    assert len(z) > 5000  # the eight downward lasers, 1809 firings each
    assert np.allclose(z, -1.3, atol=0.02)  # vertical offsets only (no noise here)
    # rings 0..6; the -1 deg laser meets dark ground at 74 m, beyond its reach on soil
    assert set(np.unique(rev.points['ring'])) == set(range(7))


def test_range_noise_has_the_configured_spread():
    scn = parse_scenario(EMPTY.replace('range_noise_m: 0.0', 'range_noise_m: 0.03'), 'e.yaml')
    rev = Simulator(scn).revolution_index(0)
    p = rev.points
    ring0 = p[p['ring'] == 0]  # -15 deg: ground at 1.3 / sin(15 deg)
    rng = np.sqrt(ring0['x'] ** 2 + ring0['y'] ** 2 + ring0['z'] ** 2)
    # the laser origin offset (11.2 mm) shifts the range slightly; the spread is the noise
    assert np.std(rng) == pytest.approx(0.03, rel=0.1)


def test_a_moving_body_is_cast_at_each_firings_time():
    scn = parse_scenario(EMPTY + """\
workers:
  - id: runner
    path:
      - {x: 4.0, y: -3.0}
      - {x: 4.0, y: 3.0, speed_mps: 1.5}
""", 'm.yaml')
    sim = Simulator(scn)
    scn_truth = [sim.scene_truth(n)['objects'][0]['y_m'] for n in (10, 11)]
    rev = sim.revolution_index(10)
    on = rev.object_index == 0
    # the body moved 0.15 m during the revolution; points sit between the two truth states
    y = rev.points['y'][on]
    assert scn_truth[0] - 0.3 < y.mean() < scn_truth[1] + 0.3
    assert dataclasses.is_dataclass(scn)
