"""Scenario loading: the shipped scenarios load; bad files are refused naming key and line."""

from __future__ import annotations

import pytest
from ros_cw_safety.sim import ScenarioError, Simulator, load_scenario, parse_scenario
from ros_cw_safety.sim.scenario import scenario_names

GOOD = """\
name: t
duration_s: 5.0
sensor:
  mount: fixed
  height_m: 1.3
statics:
  - {kind: truck, id: truck, x: 10.0, y: 0.0}
workers:
  - id: a
    worker_id: w1
    path:
      - {x: 5.0, y: 5.0}
      - {x: 6.0, y: 5.0, speed_mps: 1.0}
"""


def test_every_shipped_scenario_loads_and_builds_a_simulator():
    names = scenario_names()
    assert {'fixed_site', 'backhoe_swing', 'crowded', 'sensor_dropout',
            'elevator_hall'} <= set(names)
    for name in names:
        sim = Simulator(load_scenario(name))
        assert sim.n_revolutions() >= 10


def test_construction_scenarios_have_a_motion_area_entry_and_still_workers():
    for name in ('fixed_site', 'backhoe_swing', 'crowded', 'sensor_dropout'):
        scn = load_scenario(name)
        sim = Simulator(scn)
        entered, still = set(), set()
        for n in range(0, sim.n_revolutions(), 5):
            for o in sim.scene_truth(n)['objects']:
                if o['class'] != 'worker':
                    continue
                if o['in_motion_area']:
                    entered.add(o['object_id'])
                if not o['moving']:
                    still.add(o['object_id'])
        assert entered, name
        assert still, name


def test_a_valid_text_parses():
    scn = parse_scenario(GOOD, 'good.yaml')
    assert scn.workers[0].path[1].speed_mps == 1.0


@pytest.mark.parametrize(('text', 'match'), [
    (GOOD.replace('  height_m: 1.3', '  height_m: 1.3\n  colour: red'),
     r'good\.yaml:6: sensor\.colour: unknown key'),
    (GOOD.replace('  mount: fixed\n', ''),
     r'good\.yaml:4: sensor: missing required field "mount"'),
    (GOOD.replace('speed_mps: 1.0', 'speed_mps: -0.5'),
     r'good\.yaml:13: workers\[0\]\.path\[1\]\.speed_mps: '
     r'must be in \(0\.0, 1\.5\] m/s, got -0\.5'),
    (GOOD.replace('{x: 6.0, y: 5.0,', '{x: 6.0, y: 5.0, z: -0.8,'),
     r'good\.yaml:13: workers\[0\]\.path\[1\]\.z: '
     r'.*below the terrain \(path through the ground\)'),
    (GOOD.replace('{x: 6.0, y: 5.0,', '{x: 14.0, y: 0.0,'),
     r'good\.yaml:13: workers\[0\]\.path\[1\]: path passes through truck'),
    (GOOD.replace('    worker_id: w1\n', '    worker_id: w1\n    height_m: 2.5\n'),
     r'good\.yaml:11: workers\[0\]\.height_m: must be in \[1\.6, 1\.9\]'),
    (GOOD.replace('mount: fixed', 'mount: roof'),
     r'good\.yaml:4: sensor\.mount: must be one of fixed, machine'),
    (GOOD.replace('name: t\n', ''), r'good\.yaml:1: <top>: missing required field "name"'),
    (GOOD + '  - {id: a, path: [{x: 1.0, y: 1.0}]}\n',
     r'good\.yaml:14: workers\[1\]\.id: duplicate worker id'),
    (GOOD.replace('duration_s: 5.0', 'duration_s: [5'), r'good\.yaml:\d+: YAML syntax error'),
])
def test_a_bad_scenario_is_refused_with_one_message_naming_key_and_line(text, match):
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(text, 'good.yaml')


def test_an_unknown_worker_id_is_refused_naming_the_line():
    scn = parse_scenario(GOOD.replace('worker_id: w1', 'worker_id: nobody'), 'good.yaml')
    with pytest.raises(ScenarioError, match=r'good\.yaml:9: .*worker_id: .nobody. is not in'):
        Simulator(scn)


def test_an_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match='shipped: .*fixed_site'):
        load_scenario('no_such_site')
