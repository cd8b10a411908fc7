"""Zone geometry: machine pose, machine-relative zones, the swept motion area, time to entry."""

from __future__ import annotations

import math

from ros_cw_safety.zones.config import MachineConfig, MotionAreaConfig
from ros_cw_safety.zones.geometry import (
    MachinePose,
    SweptArea,
    Zone,
    machine_pose_from_sensor,
    time_to_entry_s,
)
from shapely.geometry import Point, Polygon

MACHINE = MachineConfig(sensor_offset_x_m=1.0, sensor_offset_y_m=0.5, max_reach_m=7.0)
SECTOR = MotionAreaConfig(swing_circle=False, margin_m=0.0, simplify_m=0.0)


def _bucket(pose: MachinePose, reach: float) -> tuple[float, float]:
    return pose.heading_point(reach)


def test_swing_centre_is_the_sensor_minus_its_rotated_offset() -> None:
    pose = machine_pose_from_sensor(1.0, 0.5, 0.0, MACHINE)
    assert math.isclose(pose.x_m, 0.0, abs_tol=1e-9) and math.isclose(pose.y_m, 0.0, abs_tol=1e-9)
    # Swung by 90 deg about the same centre: the sensor moved to (-0.5, 1.0).
    pose = machine_pose_from_sensor(-0.5, 1.0, math.pi / 2, MACHINE)
    assert math.isclose(pose.x_m, 0.0, abs_tol=1e-9) and math.isclose(pose.y_m, 0.0, abs_tol=1e-9)
    assert math.isclose(pose.yaw_rad, math.pi / 2)


def test_machine_relative_zone_swings_with_the_machine() -> None:
    behind = Zone('rear', 'semi_outdoor', 'CAUTION',
                  Polygon([(-4, -1), (-2, -1), (-2, 1), (-4, 1), (-4, -1)]), frame_id='base_link')
    assert behind.in_odom(None) is None
    assert behind.in_odom(MachinePose(0, 0, 0)).contains(Point(-3, 0))
    turned = behind.in_odom(MachinePose(0, 0, math.pi / 2))
    assert turned.contains(Point(0, -3)) and not turned.contains(Point(-3, 0))


def test_swept_area_grows_with_the_swing_and_covers_the_sector_between_poses() -> None:
    area = SweptArea(MACHINE, SECTOR)
    t = 0
    pose = MachinePose(0, 0, 0.0)
    first = area.update(t, pose, _bucket(pose, 6.0)).area
    sizes = [first]
    for k in range(1, 16):  # swing 90 deg in 1.5 s
        t = k * 100_000_000
        pose = MachinePose(0, 0, k * math.pi / 30)
        sizes.append(area.update(t, pose, _bucket(pose, 6.0)).area)
    assert all(b >= a - 1e-6 for a, b in zip(sizes, sizes[1:], strict=False))
    assert sizes[-1] > 1.8 * first
    poly = area.polygon
    for deg in (10, 30, 45, 60, 80):  # the arm passed here
        a = math.radians(deg)
        assert poly.contains(Point(5.5 * math.cos(a), 5.5 * math.sin(a))), deg
    assert not poly.contains(Point(5.5 * math.cos(math.radians(-60)),
                                   5.5 * math.sin(math.radians(-60))))


def test_swept_area_forgets_poses_older_than_the_history() -> None:
    cfg = MotionAreaConfig(swing_circle=False, margin_m=0.0, history_s=2.0, chunk_s=0.5)
    area = SweptArea(MACHINE, cfg)
    left = MachinePose(0, 0, math.pi / 2)
    area.update(0, left, _bucket(left, 6.0))
    ahead = MachinePose(0, 0, 0.0)
    for k in range(1, 40):
        area.update(k * 100_000_000, ahead, _bucket(ahead, 6.0))
    assert area.polygon.contains(Point(5.5, 0.0))
    assert not area.polygon.contains(Point(0.0, 5.5))


def test_swing_circle_uses_the_recent_reach_or_max_reach_without_bucket() -> None:
    cfg = MotionAreaConfig(swing_circle=True, margin_m=0.0, swing_circle_full_reach=False)
    area = SweptArea(MACHINE, cfg)
    pose = MachinePose(2.0, 1.0, 0.0)
    area.update(0, pose, None)
    assert math.isclose(area.reach_m, 7.0)
    assert area.polygon.contains(Point(2.0 - 6.95, 1.0))  # behind, at full reach
    area2 = SweptArea(MACHINE, cfg)
    area2.update(0, pose, _bucket(pose, 4.0))
    assert math.isclose(area2.reach_m, 4.5)  # the tip: half the bucket beyond its centre
    assert not area2.polygon.contains(Point(2.0 - 5.0, 1.0))


def test_swing_circle_is_at_full_reach_by_default_whatever_the_bucket_reach() -> None:
    # backhoe_swing: the bucket was held at 3.5 m, the truth's motion area is the 5.8 m reach
    # disc; a circle at the recent reach alerted a worker walking in 3 s late.
    pose = MachinePose(2.0, 1.0, 0.0)
    area = SweptArea(MACHINE, MotionAreaConfig(swing_circle=True, margin_m=0.0))
    area.update(0, pose, _bucket(pose, 4.0))
    assert math.isclose(area.reach_m, 4.5)
    assert area.polygon.contains(Point(2.0 - 6.95, 1.0))  # behind, at the full 7 m reach


def test_motion_area_is_no_larger_than_the_machines_tip_reach_plus_the_margin() -> None:
    # max_reach_m is the bucket tip's reach: the area is that disc plus margin_m, not more
    # (a worker 0.5 m beyond the disc was DANGER in every machine scenario).
    cfg = MotionAreaConfig(swing_circle=True, margin_m=0.3, simplify_m=0.0)
    pose = MachinePose(0.0, 0.0, 0.0)
    for bucket in (None, _bucket(pose, 6.9), _bucket(pose, 12.0)):  # none, near, misdetected
        area = SweptArea(MACHINE, cfg)
        area.update(0, pose, bucket)
        assert area.reach_m <= 7.0
        assert area.polygon.contains(Point(0.0, 7.25))
        assert not area.polygon.contains(Point(0.0, 7.45))
        assert not area.polygon.contains(Point(7.45, 0.0)) or bucket is not None


def test_time_to_entry_from_velocity() -> None:
    square = Polygon([(0, 0), (2, 0), (2, 2), (0, 2), (0, 0)])
    assert time_to_entry_s(square, 1, 1, 0, 0, 5, 0.2) == 0.0
    assert math.isclose(time_to_entry_s(square, 4, 1, -1.0, 0, 5, 0.2), 2.0)
    assert time_to_entry_s(square, 4, 1, 1.0, 0, 5, 0.2) == math.inf  # walking away
    assert time_to_entry_s(square, 4, 1, -0.1, 0, 5, 0.2) == math.inf  # too slow: noise
    assert time_to_entry_s(square, 9, 1, -1.0, 0, 5, 0.2) == math.inf  # beyond the horizon
