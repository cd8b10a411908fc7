"""The alert state machine: levels, hysteresis, debounce, time to entry, faults, the log."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
from ros_cw_safety.zones.alerts import (
    Bucket,
    GeofenceEngine,
    InputMonitor,
    overall_level,
)
from ros_cw_safety.zones.config import (
    AlertConfig,
    GeofenceConfig,
    MachineConfig,
    MotionAreaConfig,
)
from ros_cw_safety.zones.framework import Agent
from ros_cw_safety.zones.geometry import MachinePose
from ros_cw_safety.zones.site_file import parse_site
from ros_cw_safety.zones.transgressions import TransgressionLog

REV = 100_000_000  # ns per revolution
POSE = MachinePose(0.0, 0.0, 0.0)
# A 5 m swing circle (fixed reach, no bucket): the fence edge is at x = 5.0 on the axis.
CFG = GeofenceConfig(
    machine=MachineConfig(max_reach_m=5.0, arm_width_m=1.0, tail_swing_radius_m=1.0,
                          operating_hold_s=600.0),
    motion_area=MotionAreaConfig(margin_m=0.0, simplify_m=0.0),
    alert=AlertConfig(danger_radius_m=1.5, caution_buffer_m=2.0, hysteresis_m=0.3,
                      exit_hold_s=0.5, caution_time_to_entry_s=2.0),
)
SITE = parse_site({'zones': [], 'derived': {'motion_area': True}})


def _run(engine, xs, vx=0.0, bucket=None, start=0):
    levels = []
    for k, x in enumerate(xs):
        step = engine.step((start + k) * REV, POSE, [Agent(7, x, 0.0, vx, 0.0)], bucket)
        levels.append(step.alerts[0].level)
    return levels


def test_worker_walking_in_goes_caution_then_danger_on_the_first_revolution_inside() -> None:
    engine = GeofenceEngine(CFG, SITE)
    levels = _run(engine, [9.0, 7.5, 6.5, 5.2, 4.9, 4.0])
    assert levels == ['CLEAR', 'CLEAR', 'CAUTION', 'CAUTION', 'DANGER', 'DANGER']


def test_worker_on_the_fence_line_does_not_flicker() -> None:
    engine = GeofenceEngine(CFG, SITE)
    # Jitter of +-0.2 m across the edge at 5.0 m: within the 0.3 m hysteresis.
    xs = [4.9] + [5.0 + 0.2 * (-1) ** k for k in range(40)]
    levels = _run(engine, xs)
    assert set(levels) == {'DANGER'}


def test_exit_is_held_for_exit_hold_then_lowered_with_one_event() -> None:
    engine = GeofenceEngine(CFG, SITE)
    _run(engine, [4.0])
    events = []
    levels = []
    for k in range(1, 12):
        step = engine.step(k * REV, POSE, [Agent(7, 5.6, 0.0)], None)
        levels.append(step.alerts[0].level)
        events += step.events
    assert levels[:5] == ['DANGER'] * 5  # 0.5 s hold
    assert levels[-1] == 'CAUTION'
    assert [(e.kind, e.previous, e.level) for e in events] == [('change', 'DANGER', 'CAUTION')]


def test_enter_debounce_needs_consecutive_revolutions() -> None:
    cfg = replace(CFG, alert=replace(CFG.alert, enter_revolutions=3))
    engine = GeofenceEngine(cfg, SITE)
    levels = _run(engine, [8.0, 4.0, 8.0, 4.0, 4.0, 4.0])
    assert levels == ['CLEAR', 'CLEAR', 'CLEAR', 'CLEAR', 'CLEAR', 'DANGER']


def test_caution_by_time_to_entry_before_the_buffer() -> None:
    engine = GeofenceEngine(CFG, SITE)
    # 7.6 m: outside the 2 m buffer (edge at 7.0); heading in at 1.5 m/s: 1.7 s to entry.
    step = engine.step(0, POSE, [Agent(1, 7.6, 0.0, -1.5, 0.0)], None)
    assert step.alerts[0].level == 'CAUTION'
    assert math.isclose(step.alerts[0].time_to_entry_s, 2.6 / 1.5, rel_tol=0.05)
    engine2 = GeofenceEngine(CFG, SITE)
    step = engine2.step(0, POSE, [Agent(1, 7.6, 0.0, 1.5, 0.0)], None)  # walking away
    assert step.alerts[0].level == 'CLEAR'


def test_danger_near_the_bucket_and_inside_only_caution_when_the_machine_stopped() -> None:
    cfg = replace(CFG, machine=replace(CFG.machine, operating_hold_s=1.0))
    engine = GeofenceEngine(cfg, SITE)
    bucket = Bucket(4.0, 0.0, 0.0, 0.0, 0)
    step = engine.step(0, POSE, [Agent(1, 4.0, 1.2)], bucket)
    assert step.alerts[0].level == 'DANGER'
    assert math.isclose(step.alerts[0].distance_to_bucket_m, 1.2)
    # Still for > operating_hold_s: the machine is stopped; inside the area is CAUTION.
    for k in range(1, 40):
        step = engine.step(k * REV, POSE, [Agent(1, 2.5, -2.0)],
                           Bucket(4.0, 0.0, 0.0, 0.0, k * REV))
    assert step.machine_state == 'stopped'
    assert step.alerts[0].level == 'CAUTION'


def test_unconfirmed_tracks_are_not_agents_and_lost_tracks_hold_then_exit() -> None:
    engine = GeofenceEngine(CFG, SITE)
    step = engine.step(0, POSE, [Agent(1, 4.0, 0.0, confirmed=False)], None)
    assert step.alerts == []
    engine.step(REV, POSE, [Agent(2, 4.0, 0.0)], None)
    step = engine.step(2 * REV, POSE, [], None)
    assert step.alerts[0].lost and step.alerts[0].level == 'DANGER'
    step = engine.step(15 * REV, POSE, [], None)
    assert step.alerts == []
    assert [(e.kind, e.level) for e in step.events] == [('exit', 'CLEAR')]
    assert len(step.transgressions) == 1


def test_configured_zone_raises_its_level_and_names_the_zone() -> None:
    site = parse_site({'derived': {'motion_area': False}, 'zones': [{
        'name': 'spoil', 'category': 'outdoor', 'alert_level': 'CAUTION',
        'polygon': [[10, 10], [12, 10], [12, 12], [10, 12], [10, 10]]}]})
    engine = GeofenceEngine(CFG, site)
    step = engine.step(0, None, [Agent(1, 11.0, 11.0), Agent(2, 0.0, 0.0)], None)
    by_id = {a.agent.track_id: a for a in step.alerts}
    assert (by_id[1].level, by_id[1].zone, by_id[1].zone_category) == \
        ('CAUTION', 'spoil', 'outdoor')
    assert by_id[2].level == 'CLEAR'


@pytest.mark.parametrize('stale', ['points', 'odom', 'tracks'])
def test_each_stale_input_is_a_fault_at_once_and_recovers(stale: str) -> None:
    limits = {'points': 0.3, 'odom': 0.4, 'tracks': 0.4, 'identities': 3.0}
    mon = InputMonitor(limits, ('tracks', 'points', 'odom'))
    assert mon.faults(0)[0] == ('tracks', 'points', 'odom')  # never seen: stale
    t = 10**9
    for name in limits:
        mon.seen(name, t)
    assert mon.faults(t + 100_000_000) == ((), ())
    for name in limits:
        if name != stale:
            mon.seen(name, t + 600_000_000)
    needed, _ = mon.faults(t + 600_000_000)
    assert needed == (stale,)
    # FAULT wins over every agent level, CLEAR included.
    assert overall_level('CLEAR', needed) == 'FAULT'
    assert overall_level('DANGER', needed) == 'FAULT'
    mon.seen(stale, t + 650_000_000)
    assert mon.faults(t + 650_000_000) == ((), ())
    assert overall_level('CLEAR', ()) == 'CLEAR'


def test_sensor_error_is_a_fault_and_stale_identities_are_named_but_not_a_fault() -> None:
    mon = InputMonitor({'tracks': 0.4, 'identities': 3.0}, ('tracks',))
    mon.seen('tracks', 0)
    mon.seen('identities', 0)
    mon.set_sensor_error('vlp16_driver: no packets for 0.5 s')
    assert mon.faults(100_000_000) == (('sensor',), ())
    mon.set_sensor_error('')
    mon.seen('tracks', 4 * 10**9)
    assert mon.faults(4 * 10**9) == ((), ('identities',))


def test_danger_episode_is_appended_to_the_transgression_log(tmp_path) -> None:
    engine = GeofenceEngine(CFG, SITE)
    log = TransgressionLog(tmp_path / 'log' / 'transgressions.jsonl')
    named = Agent(3, 4.0, 0.0, worker_id='w3', worker_name='Sato', identity='MATCHED')
    for k in range(10):
        log.write(engine.step(k * REV, POSE, [named], None).transgressions)
    away = replace(named, x_m=12.0)
    for k in range(10, 30):
        log.write(engine.step(k * REV, POSE, [away], None).transgressions)
    log.close()
    log2 = TransgressionLog(tmp_path / 'log' / 'transgressions.jsonl')  # appends, never truncates
    log2.write(engine.close(40 * REV))
    log2.close()
    lines = (tmp_path / 'log' / 'transgressions.jsonl').read_text().splitlines()
    assert len(lines) == 1
    rec = json.loads(lines[0])
    assert rec['worker_name'] == 'Sato' and rec['zone'] == 'motion_area'
    assert math.isclose(rec['duration_s'], 1.5)  # 1.0 s inside + 0.5 s exit hold


def test_a_track_taller_than_a_person_is_no_agent_but_every_person_height_is() -> None:
    # The boom or bucket seen as a "worker" for a second (2.33 m tall in every machine
    # scenario) raised false DANGERs; workers measured 0.4-2.05 m.
    engine = GeofenceEngine(CFG, SITE)
    for k, h in enumerate((0.4, 1.0, 1.75, 2.05, math.nan)):
        step = engine.step(k * REV, POSE, [Agent(k, 3.0, 0.0, height_m=h)], None)
        assert [a.level for a in step.alerts if a.agent.track_id == k] == ['DANGER']
    engine = GeofenceEngine(CFG, SITE)
    step = engine.step(0, POSE, [Agent(9, 3.0, 0.0, height_m=2.33)], None)
    assert step.alerts == []


def test_track_statuses_parse_into_agents_with_height_and_age_and_the_freshest_bucket() -> None:
    from ros_cw_safety.zones.track_input import parse_tracks

    statuses = [
        ('track/3', 'worker', {'id': '3', 'class': 'worker', 'x_m': '1.0', 'y_m': '2.0',
                               'height_m': '1.7', 'age_s': '4.5', 'confirmed': 'false'}),
        ('track/4', 'bucket', {'class': 'bucket', 'x_m': '5', 'y_m': '0', 'last_seen_ns': '7'}),
        ('track/5', 'bucket', {'class': 'bucket', 'x_m': '6', 'y_m': '0', 'last_seen_ns': '9'}),
        ('track/6', 'worker', {'class': 'worker', 'x_m': 'nan', 'y_m': '0'}),
        ('track/x', 'worker', {'class': 'worker', 'x_m': '0', 'y_m': '0'}),
        ('track/8', 'static', {'class': 'static', 'x_m': '0', 'y_m': '0'}),
    ]
    p = parse_tracks(statuses, ('worker',))
    assert [(a.track_id, a.height_m, a.age_s, a.confirmed) for a in p.agents] == \
        [(3, 1.7, 4.5, False)]
    assert p.bucket.x_m == 6.0 and p.bad == 2


def test_machine_counts_as_operated_without_a_bucket_and_stopped_only_when_the_bucket_is_still(
) -> None:
    from ros_cw_safety.zones.alerts import MachineState

    cfg = MachineConfig(operating_hold_s=1.0)
    still = MachineState(cfg)
    unseen = MachineState(cfg)
    parked = Bucket(5.0, 0.0)
    for k in range(30):  # 3 s of a fixed scanner: the pose never changes
        s_still = still.update(k * REV, POSE, parked)
        s_unseen = unseen.update(k * REV, POSE, None)
    assert s_still == 'stopped'
    assert s_unseen == 'operated'  # the front is not seen: fail safe
