"""What the VLP-16 on the swinging backhoe sees of the site and of the machine itself."""

import dataclasses
import math

import numpy as np
import pytest
from ros_cw_safety.sim import Simulator, load_scenario

BEARINGS = range(0, 360, 15)  # deg, counter-clockwise from the boom direction
# the boom/arm, raised for the dump, hides a narrow sector front-right (see backhoe_swing.yaml)
BOOM_SHADOW = {330, 345}


def _ring_counts(scn, t_s: float) -> dict[int, int]:
    """Points on a standing body at 10 m from the swing centre at every 15 deg bearing."""
    sim = Simulator(scn, seed=0)
    n = int(t_s / sim.revolution_s)
    m = sim.scene.state(n * sim.revolution_s).machine
    for b in BEARINGS:
        a = m.upper_yaw + math.radians(b)
        # 2.6 m apart on the circle: the bodies do not hide one another
        sim.add_test_body(m.x + 10 * math.cos(a), m.y + 10 * math.sin(a), object_id=f'p{b}')
    rev = sim.revolution_index(n)
    ids = [o['object_id'] for o in rev.truth['objects']]
    return {b: int(np.sum(rev.object_index == ids.index(f'p{b}'))) for b in BEARINGS}


def _bare(scn):
    return dataclasses.replace(scn, workers=(), statics=(), ropes=())


@pytest.mark.parametrize('t_s', [0.0, 3.0, 9.0])  # dig start, bucket in the pit, dump
def test_the_machine_hides_a_body_at_10m_only_behind_the_raised_boom(t_s) -> None:
    counts = _ring_counts(_bare(load_scenario('backhoe_swing')), t_s)
    hidden = {b for b, c in counts.items() if c < 5}
    assert hidden <= BOOM_SHADOW, counts
    # in front and to the sides the whole body; behind the cab roof hides the legs only
    front_and_sides = {b % 360 for b in range(-60, 136, 15)} - BOOM_SHADOW
    assert all(counts[b] >= 20 for b in front_and_sides), counts


def test_the_machine_is_seen_but_only_near_the_sensor() -> None:
    sim = Simulator(_bare(load_scenario('backhoe_swing')), seed=0)
    rev = sim.revolution_index(0)
    ids = [o['object_id'] for o in rev.truth['objects']]
    p = rev.points[rev.object_index == ids.index('machine')]
    assert len(p) > 100  # cab roof and deck behind the roof-corner mount
    assert float(np.max(np.hypot(p['x'], p['y']))) < 3.0
    assert float(np.max(p['z'])) < 0.0  # nothing of the machine above the sensor


def test_the_parked_truck_is_the_only_shadow_to_the_left() -> None:
    counts = _ring_counts(load_scenario('backhoe_swing'), 0.0)  # workers and statics in place
    hidden = {b for b, c in counts.items() if c < 5}
    # the dump truck 4.5 m to the left of the swing centre (y 5.6, 6.5 m long, 2.8 m high)
    assert {60, 75, 90, 105, 120} <= hidden, counts
    assert not hidden & set(range(-90, 46, 15)), counts  # nothing else hides the front
