"""False DANGER from the machine itself: a misdetected bucket, boom/cab seen as a worker."""

from __future__ import annotations

import math
from dataclasses import replace

from ros_cw_safety.zones.alerts import Bucket, GeofenceEngine
from ros_cw_safety.zones.config import AlertConfig, GeofenceConfig, MachineConfig, MotionAreaConfig
from ros_cw_safety.zones.framework import Agent
from ros_cw_safety.zones.geometry import MachinePose
from ros_cw_safety.zones.site_file import parse_site
from shapely.geometry import Point

REV = 100_000_000  # ns per revolution
OMEGA = 0.6  # rad/s swing, as on backhoe_swing (the ghosts moved at 1.5-2 m/s at 3 m)
# A machine-mounted sensor (offset inside the 4.2 x 2.6 m body), 5.8 m reach.
CFG = GeofenceConfig(
    machine=MachineConfig(max_reach_m=5.8, arm_width_m=1.0, tail_swing_radius_m=2.3,
                          operating_hold_s=600.0),
    motion_area=MotionAreaConfig(margin_m=0.3, simplify_m=0.0),
    alert=AlertConfig(),
)
SITE = parse_site({'zones': [], 'derived': {'motion_area': True}})


def _pose(k: int, omega: float = OMEGA) -> MachinePose:
    return MachinePose(0.0, 0.0, omega * k * REV * 1e-9)


def _on_arm(tid: int, pose: MachinePose, r: float, omega: float, lateral: float = 0.0) -> Agent:
    """A track at ``r`` along the arm (plus ``lateral``), moving rigidly with the swing."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    x, y = r * c - lateral * s, r * s + lateral * c
    return Agent(tid, x, y, -omega * y, omega * x)


def _levels(engine: GeofenceEngine, n: int, make, omega: float = OMEGA, start: int = 0,
            bucket=None) -> list[str]:
    out = []
    for k in range(start, start + n):
        pose = _pose(k, omega)
        step = engine.step(k * REV, pose, make(k, pose), bucket)
        out.append(step.level)
    return out


def test_bucket_track_beyond_the_reach_is_ignored_and_does_not_stretch_the_area() -> None:
    # backhoe_swing: worker w2 at 8.6-9.4 m (reach 5.8) flickered to class bucket; the arm
    # strip went out to him and he was DANGER twice while outside the truth's disc.
    engine = GeofenceEngine(CFG, SITE)
    worker_bucket = Bucket(8.7, 0.0, last_seen_ns=0)
    for k in range(5):
        engine.step(k * REV, MachinePose(0.0, 0.0, 0.0), [], replace(worker_bucket,
                                                                      last_seen_ns=k * REV))
    assert engine.bucket is None
    assert not engine.motion_area.contains(Point(8.7, 0.0))
    step = engine.step(5 * REV, MachinePose(0.0, 0.0, 0.0), [Agent(16, 8.7, 0.0)], None)
    assert step.level != 'DANGER'
    # A bucket within the reach (+ tolerance) is used.
    engine.step(6 * REV, MachinePose(0.0, 0.0, 0.0), [], Bucket(6.0, 0.0, last_seen_ns=6 * REV))
    assert engine.bucket is not None


def test_ghost_appearing_on_the_arm_and_moving_with_the_swing_is_not_an_agent() -> None:
    engine = GeofenceEngine(CFG, SITE)
    _levels(engine, 3, lambda k, p: [])  # the area exists
    levels = _levels(engine, 10, lambda k, p: [_on_arm(24, p, 3.0, OMEGA, lateral=-0.2)],
                     start=3)
    assert set(levels) == {'CLEAR'}


def test_person_appearing_on_the_arm_line_standing_still_while_it_swings_is_danger() -> None:
    engine = GeofenceEngine(CFG, SITE)
    _levels(engine, 3, lambda k, p: [])
    levels = _levels(engine, 3, lambda k, p: [Agent(30, 3.0, 0.5)], start=3)
    assert levels == ['DANGER'] * 3


def test_nothing_is_filtered_while_the_machine_does_not_swing() -> None:
    # Without a swing a part and a person standing still look the same: keep the person.
    engine = GeofenceEngine(CFG, SITE)
    _levels(engine, 3, lambda k, p: [], omega=0.0)
    levels = _levels(engine, 3, lambda k, p: [Agent(31, 3.0, 0.0)], omega=0.0, start=3)
    assert levels == ['DANGER'] * 3


def test_worker_walking_in_along_the_swing_is_alerted_on_the_first_revolution_inside() -> None:
    # A real entry comes from outside: never filtered, even moving like the arm.
    engine = GeofenceEngine(CFG, SITE)
    radii = [9.0, 8.0, 7.0, 6.4, 6.0, 5.5, 5.0, 4.0, 3.0, 3.0, 3.0]

    def walk(k, p):
        a = _on_arm(40, p, radii[k], OMEGA)
        return [a]

    levels = _levels(engine, len(radii), walk)
    first_inside = next(i for i, r in enumerate(radii) if r <= 5.8 + 0.3)
    assert levels[first_inside] == 'DANGER'
    assert set(levels[first_inside:]) == {'DANGER'}


def test_track_appearing_next_to_the_swing_centre_and_moving_is_the_cab() -> None:
    # fixed_site: worker tracks reappeared at 1.6 m from the swing centre, carried round by
    # the cab at ~1 m/s (a fixed scanner sees no swing); a still one there is kept.
    engine = GeofenceEngine(CFG, SITE)
    _levels(engine, 3, lambda k, p: [], omega=0.0)
    cab = _levels(engine, 8, lambda k, p: [Agent(1, 1.5 - 0.1 * (k - 3), 0.7, -1.0, 0.1)],
                  omega=0.0, start=3)
    assert set(cab) == {'CLEAR'}
    still = _levels(engine, 3, lambda k, p: [Agent(5, -1.2, -1.1)], omega=0.0, start=11)
    assert still == ['DANGER'] * 3


def test_a_machine_part_stays_one_until_it_is_seen_outside_the_area() -> None:
    engine = GeofenceEngine(CFG, SITE)
    _levels(engine, 3, lambda k, p: [])
    # Appears on the arm, then drifts off the arm strip (tracker lag): still the part.
    levels = _levels(engine, 8, lambda k, p: [_on_arm(95, p, 3.3, OMEGA, lateral=0.3 * (k - 3))],
                     start=3)
    assert set(levels) == {'CLEAR'}
    # Seen outside the motion area, then back in: now an ordinary track from outside.
    _levels(engine, 1, lambda k, p: [Agent(95, 7.5, 0.0)], start=11)
    back = _levels(engine, 2, lambda k, p: [_on_arm(95, p, 3.3, OMEGA)], start=12)
    assert back == ['DANGER'] * 2


def test_fixed_scanner_takes_the_arm_heading_from_the_bucket() -> None:
    # Sensor 8 m off the swing centre: its odometry heading is no swing; the arm points at
    # the bucket, whose turn about the centre gives the swing rate.
    machine = replace(CFG.machine, sensor_offset_x_m=3.2, sensor_offset_y_m=-8.0)
    engine = GeofenceEngine(replace(CFG, machine=machine), SITE)
    pose = MachinePose(0.0, 0.0, 0.0)
    h = math.pi / 2  # arm along +y
    levels = []
    for k in range(6):
        bucket = Bucket(0.0, 4.0, -OMEGA * 4.0, 0.0, last_seen_ns=k * REV)
        agents = [] if k < 3 else [Agent(60, 0.0, 3.0, -OMEGA * 3.0, 0.0)]
        levels.append(engine.step(k * REV, pose, agents, bucket).level)
    assert levels[3:] == ['CLEAR'] * 3
    assert math.isclose(h, math.atan2(engine.bucket.y_m, engine.bucket.x_m))
    # The filter can be switched off.
    engine = GeofenceEngine(replace(CFG, machine=machine, alert=replace(
        CFG.alert, machine_part_filter=False)), SITE)
    for k in range(6):
        bucket = Bucket(0.0, 4.0, -OMEGA * 4.0, 0.0, last_seen_ns=k * REV)
        agents = [] if k < 3 else [Agent(60, 0.0, 3.0, -OMEGA * 3.0, 0.0)]
        level = engine.step(k * REV, pose, agents, bucket).level
    assert level == 'DANGER'


def test_bucket_ghost_is_filtered_when_the_revolution_is_decided_before_its_odometry() -> None:
    # backhoe_swing: the tracks of a revolution often arrive before its odometry, so the
    # engine gets the previous revolution's pose again. The swing rate must come from distinct
    # odometry stamps: measured between revolutions it read 0 rad/s on the repeated pose, and
    # the lifted bucket, classed worker for two revolutions at 3 m, was DANGER (1 false event).
    engine = GeofenceEngine(CFG, SITE)
    for k in range(5):
        engine.step(k * REV, _pose(k), [], None, pose_stamp_ns=k * REV)
    late = _pose(4)  # revolution 5's odometry not here yet
    step = engine.step(5 * REV, late, [_on_arm(94, _pose(5), 3.0, OMEGA)], None,
                       pose_stamp_ns=4 * REV)
    assert len(engine.swing_rates_rad_s) == 1
    assert math.isclose(engine.swing_rates_rad_s[0], OMEGA)  # kept from the last odometry
    assert step.level == 'CLEAR'
    # The next revolution's odometry arrives on time: still a machine part, rate unchanged.
    step = engine.step(6 * REV, _pose(6), [_on_arm(94, _pose(6), 3.0, OMEGA)], None,
                       pose_stamp_ns=6 * REV)
    assert math.isclose(engine.swing_rates_rad_s[0], OMEGA)
    assert step.level == 'CLEAR'


def test_a_person_is_still_danger_when_the_odometry_is_late() -> None:
    # The kept swing rate changes nothing for a person standing still on the arm line.
    engine = GeofenceEngine(CFG, SITE)
    for k in range(5):
        engine.step(k * REV, _pose(k), [], None, pose_stamp_ns=k * REV)
    levels = [engine.step(k * REV, _pose(k - 1), [Agent(31, 3.0, 0.4)], None,
                          pose_stamp_ns=(k - 1) * REV).level for k in range(5, 8)]
    assert levels == ['DANGER'] * 3


def test_the_swing_rate_is_forgotten_when_the_odometry_stops() -> None:
    engine = GeofenceEngine(CFG, SITE)
    for k in range(3):
        engine.step(k * REV, _pose(k), [], None, pose_stamp_ns=k * REV)
    assert engine.swing_rates_rad_s
    engine.step(10 * REV, _pose(2), [], None, pose_stamp_ns=2 * REV)  # 0.8 s without odometry
    assert engine.swing_rates_rad_s == []
