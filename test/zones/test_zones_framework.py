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
        ended = {(a.kind, a.agent_id) for a in out if a.state == 'ended'}
        # unseen activities are held for hold_s (1 s), then end
        assert (('alerted_near_construction_vehicle', 4) in ended) == (k == 10)
        waits = [a for a in out if a.kind == 'waiting_for_elevator']
        assert bool(waits) == (k >= 21)  # reported after waiting_min_s (2 s) of stopping there
    active = [a for a in out if a.state == 'active']
    assert [(a.kind, a.subject) for a in active] == [('waiting_for_elevator', 'elevator_1_door')]
    assert active[0].start_ns == 1 * REV  # ... and starts when the agent stopped there
    assert active[0].key == 'activity/waiting_for_elevator/1'


def test_near_vehicle_only_in_the_machines_zones_and_on_danger() -> None:
    cls = ActivityClassifier(vehicle_zones=frozenset({'motion_area'}))
    agents = [Agent(1, 0.0, 0.0), Agent(2, 5.0, 0.0), Agent(3, 9.0, 0.0)]
    levels = {1: ('DANGER', 'motion_area', 'semi_outdoor'),
              2: ('CAUTION', 'elevator_1_fence', 'semi_outdoor'),  # a hall's door fence
              3: ('CAUTION', 'motion_area', 'semi_outdoor')}  # stopped machine / margin
    acts = cls.update(0, agents, levels, [Modifier('machine', 'machine', 'operated')], [])
    assert {(a.kind, a.agent_id) for a in acts} == {('alerted_near_construction_vehicle', 1)}


def test_getting_on_off_needs_motion_and_waiting_areas_define_waiting() -> None:
    cls = ActivityClassifier()
    opened = Modifier('elevator_1_door', 'elevator_door', 'opened', DOOR)
    area = Resource('elevator_1_waiting', 'waiting_area', box(1.0, 6.0, 2.8, 7.85))
    # standing still in the car behind an open door is not getting on or off
    acts = cls.update(0, [Agent(1, 1.9, 8.6, status='stopping'), Agent(2, 1.9, 7.7)],
                      {}, [opened], [area])
    assert {(a.kind, a.agent_id) for a in acts} == {('getting_on_off_elevator', 2)}
    # inside the car with the door closed: no waiting (the waiting area is the hall side)
    cls = ActivityClassifier()
    closed = Modifier('elevator_1_door', 'elevator_door', 'closed', DOOR)
    for k in range(30):
        acts = cls.update(k * REV, [Agent(1, 1.9, 8.6, status='stopping'),
                                    Agent(2, 1.9, 6.5, status='stopping')], {}, [closed], [area])
    assert {(a.kind, a.agent_id, a.subject) for a in acts} == {
        ('waiting_for_elevator', 2, 'elevator_1_waiting')}


def test_zones_core_never_imports_rclpy() -> None:
    root = Path(__file__).resolve().parents[2] / 'ros_cw_safety' / 'zones'
    for path in root.glob('*.py'):
        tree = ast.parse(path.read_text())
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or '' for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        assert not [m for m in names if m.split('.')[0] in ('rclpy', 'ros_cw_safety.ros')
                    or m.startswith('ros_cw_safety.ros.')], path.name
