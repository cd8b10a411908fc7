"""A fixed scanner's odometry: the pose is held, only a bumped mount moves it (no ROS)."""

from __future__ import annotations

import math

import numpy as np
from odometry_synthetic import REVOLUTION_S, SyntheticSite, pose, yaw_of
from ros_cw_safety.odometry import (
    STATUS_MOUNT_MOVED,
    STATUS_OK,
    LidarOdometry,
    OdometryConfig,
)

T0_NS = 1_700_000_000_000_000_000


def _walker(t: float):
    # A person-sized box walking across the yard at 1.2 m/s: moving points in every revolution.
    return (4.0 + 1.2 * t, -3.0, 0.9), (0.5, 0.4, 1.8)


def _run(site: SyntheticSite, n: int, cfg: OdometryConfig):
    odo = LidarOdometry(cfg)
    return odo, [odo.register(site.revolution(k * REVOLUTION_S),
                              T0_NS + round(k * REVOLUTION_S * 1e9)) for k in range(n)]


def test_a_still_scanner_keeps_exactly_the_first_pose_while_people_walk_past() -> None:
    site = SyntheticSite(lambda t: pose(), movers=[_walker], noise_m=0.03, seed=2)
    odo, held = _run(site, 40, OdometryConfig(max_num_threads=1, fixed_mount=True))
    assert all(r.status == STATUS_OK for r in held), {r.status for r in held}
    assert all(np.array_equal(r.pose, np.eye(4)) for r in held)
    assert all(not r.linear_velocity.any() and not r.angular_velocity.any() for r in held)
    # The check registration itself stays within the tolerance (it is measured, not skipped).
    assert max(r.correction_m for r in held) < OdometryConfig().fixed_mount_tolerance_m
    assert odo.counters.mount_moves == 0


def test_a_bumped_mount_moves_the_pose_after_the_confirmation_run_only() -> None:
    bump_s = 2.0

    def knocked(t: float) -> np.ndarray:
        # Knocked 3 deg round and 0.2 m sideways at 2 s, then still again.
        return pose() if t < bump_s else pose(math.radians(3.0), 0.0, 0.2)

    site = SyntheticSite(knocked, noise_m=0.01, seed=4)
    cfg = OdometryConfig(max_num_threads=1, fixed_mount=True)
    odo, out = _run(site, 40, cfg)
    first_bumped = round(bump_s / REVOLUTION_S) + 1  # the first revolution wholly after it
    moved = [k for k, r in enumerate(out) if r.status == STATUS_MOUNT_MOVED]
    assert len(moved) == 1 and odo.counters.mount_moves == 1
    # One revolution that disagrees must not move it: the confirmation run holds the pose.
    assert first_bumped + cfg.fixed_mount_confirm_revolutions - 2 <= moved[0] \
        <= first_bumped + cfg.fixed_mount_confirm_revolutions
    assert all(np.array_equal(r.pose, np.eye(4)) for r in out[:moved[0]])
    after = out[moved[0]].pose
    assert abs(math.degrees(yaw_of(after)) - 3.0) < 0.3
    assert abs(after[1, 3] - 0.2) < 0.05
    # odom stays the site frame: the later revolutions hold the new pose.
    assert all(np.array_equal(r.pose, after) for r in out[moved[0] + 1:])
    assert abs(odo.counters.last_mount_move_deg - 3.0) < 0.3

