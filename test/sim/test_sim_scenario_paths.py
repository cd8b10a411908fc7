"""Shipped scenarios are physically possible: no worker walks through the machine or a vehicle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_cw_safety.sim.scenario import load_scenario, scenario_names
from ros_cw_safety.sim.scene import Scene, person_body

PERSON_RADIUS_M = 0.2  # half a person's width in plan: closer than this to a box is inside it
SOLID = ('machine', 'truck', 'box')  # a person stands next to these, never in them
STEP_S = 0.1


def _overlaps(scene: Scene, t: float) -> list[str]:
    """'worker in body' for each worker standing inside a solid box at sim time ``t``."""
    st = scene.state(t)
    people = [b for b in st.bodies if b.cls == 'worker' and b.present]
    out = []
    for solid in (b for b in st.bodies if b.cls in SOLID):
        for c, h, yaw in zip(solid.box_c, solid.box_h, solid.box_yaw, strict=True):
            cy, sy = math.cos(yaw), math.sin(yaw)
            for p in people:
                dx, dy = p.centre[0] - c[0], p.centre[1] - c[1]
                lx, ly = cy * dx + sy * dy, -sy * dx + cy * dy
                low, high = p.z_range()
                if (abs(lx) < h[0] + PERSON_RADIUS_M and abs(ly) < h[1] + PERSON_RADIUS_M
                        and low < c[2] + h[2] and high > c[2] - h[2]):
                    out.append(f'{p.object_id} in {solid.object_id} at t={t:.1f} s '
                               f'({p.centre[0]:.1f}, {p.centre[1]:.1f})')
    return out


@pytest.mark.parametrize('name', scenario_names())
def test_no_worker_walks_through_the_machine_or_a_vehicle(name):
    scn = load_scenario(name)
    scene = Scene(scn)
    bad = sorted({msg for t in np.arange(0.0, scn.duration_s, STEP_S)
                  for msg in _overlaps(scene, t)})
    assert not bad, f'{name}: {len(bad)} instants, first {bad[:3]}'


def test_the_check_finds_a_worker_walking_through_the_machine():
    scn = load_scenario('fixed_site')
    scene = Scene(scn)
    m = scene.machine.state_and_bodies(0.0)[0]
    # A body placed by hand on the swing centre stands in the machine.
    scene.extra = [person_body('intruder', m.x, m.y, 0.0, 0.0, 'standing', 1.75)]
    assert any('intruder in machine' in s for s in _overlaps(scene, 0.0))
