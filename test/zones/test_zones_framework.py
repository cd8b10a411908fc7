"""Agents, modifiers, resources and activities (the papers' framework), and the pure core."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
from ros_cw_safety.zones.framework import (
    ActivityClassifier,
    Agent,
    Modifier,
    Resource,
    door_state,
)
from ros_cw_safety.zones.site_file import DoorSpec
from shapely.geometry import Point, box

REV = 100_000_000
DOOR = box(1.4, 7.85, 2.4, 8.05)


def test_door_state_from_points_on_the_leaf() -> None:
    spec = DoorSpec('door_1', 'elevator_door', DOOR, -0.5, 1.0, 15)
    rng = np.random.default_rng(0)
    leaf = np.column_stack([rng.uniform(1.5, 2.3, 40), np.full(40, 7.95),
                            rng.uniform(-0.4, 0.9, 40)])
    car = np.column_stack([rng.uniform(1.5, 2.3, 40), np.full(40, 9.0),
                           rng.uniform(-0.4, 0.9, 40)])
    assert door_state(spec, leaf) == 'closed'
    assert door_state(spec, car) == 'opened'


def test_activities_of_the_elevator_hall_and_the_site() -> None:
    cls = ActivityClassifier()
    door = Modifier('elevator_1_door', 'elevator_door', 'opened', DOOR)
    chair = Resource('chair_1', 'chair', Point(7.4, 3.0).buffer(0.3))
    button = Resource('button_1', 'elevator_button', Point(0.8, 7.9).buffer(0.2))
    agents = [Agent(1, 1.9, 7.5), Agent(2, 7.4, 3.2, status='sitting'),
              Agent(3, 0.4, 7.6, status='stopping'), Agent(4, 20.0, 0.0)]
    levels = {4: ('DANGER', 'motion_area', 'semi_outdoor')}
    machine = Modifier('machine', 'machine', 'operated')
    acts = cls.update(0, agents, levels, [door, machine], [chair, button])
    kinds = {(a.kind, a.agent_id, a.subject) for a in acts}
    assert kinds == {
        ('getting_on_off_elevator', 1, 'elevator_1_door'),
        ('sitting', 2, 'chair_1'),
        ('calling_elevator', 3, 'button_1'),
        ('alerted_near_construction_vehicle', 4, 'machine'),
    }
    assert all(a.state == 'active' and a.start_ns == 0 for a in acts)
    # The door closes; agent 1 stops in front of it and waits; the alert on 4 ends.
    closed = Modifier('elevator_1_door', 'elevator_door', 'closed', DOOR)
    waiting = [Agent(1, 1.9, 6.5, status='stopping')]
    out = []
    for k in range(1, 30):
        out = cls.update(k * REV, waiting, {}, [closed, machine], [])
        if k == 1:
            ended = {(a.kind, a.agent_id) for a in out if a.state == 'ended'}
            assert ('alerted_near_construction_vehicle', 4) in ended
    active = [a for a in out if a.state == 'active']
    assert [(a.kind, a.subject) for a in active] == [('waiting_for_elevator', 'elevator_1_door')]
    assert active[0].start_ns == 21 * REV  # after waiting_min_s (2 s) of stopping there
    assert active[0].key == 'activity/waiting_for_elevator/1'


def test_zones_core_never_imports_rclpy() -> None:
    root = Path(__file__).resolve().parents[2] / 'ros_cw_safety' / 'zones'
    for path in root.glob('*.py'):
        tree = ast.parse(path.read_text())
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or '' for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        assert not [m for m in names if m.split('.')[0] in ('rclpy', 'ros_cw_safety.ros')
                    or m.startswith('ros_cw_safety.ros.')], path.name
