"""KISS-ICP odometry: accuracy on simulated swings and drives, health flags, resets (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from odometry_synthetic import (
    REVOLUTION_S,
    SyntheticSite,
    drive_pose,
    pose,
    relative,
    swing_pose,
    yaw_of,
)
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.odometry import (
    STATUS_DEGENERATE,
    STATUS_INSUFFICIENT,
    STATUS_OK,
    STATUS_RESET,
    STATUS_RESTARTED,
    LidarOdometry,
    OdometryConfig,
)

T0_NS = 1_700_000_000_000_000_000


def _run(site: SyntheticSite, n: int, cfg: OdometryConfig | None = None):
    odo = LidarOdometry(cfg or OdometryConfig(max_num_threads=1))
    ref = site.sensor_pose(0.0)
    out = []
    for k in range(n):
        t0 = k * REVOLUTION_S
        r = odo.register(site.revolution(t0), T0_NS + round(t0 * 1e9))
        out.append((relative(ref, site.sensor_pose(t0)), r))
    return odo, out


def test_odometry_follows_a_short_swing_and_reports_its_twist() -> None:
    site = SyntheticSite(swing_pose(10.0), n_azimuth=900)
    _, out = _run(site, 25)
    truth, last = out[-1]
    assert math.degrees(yaw_of(truth)) > 25.0
    # Loose regression bound; the 360-degree accuracy targets are measured by
    # bench/bench_odometry.py.
    assert abs(math.degrees(yaw_of(relative(truth, last.pose)))) <= 6.0
    assert last.angular_velocity[2] > 0.3


def test_a_revolution_from_another_place_is_a_failed_registration_and_resets() -> None:
    still = SyntheticSite(lambda t: pose())
    odo = LidarOdometry(OdometryConfig(max_num_threads=1, max_correction_m=0.5))
    for k in range(5):
        odo.register(still.revolution(0.0), T0_NS + k * 100_000_000)
    # A 1.5 m jump in 0.1 s: the match is found but no machine moves like that.
    elsewhere = SyntheticSite(lambda t: pose(x=1.5, y=0.0)).revolution(0.0)
    r = odo.register(elsewhere, T0_NS + 5 * 100_000_000)
    if r.status != STATUS_RESET:
        pytest.fail(f'expected a reset, got {r.status} (correction {r.correction_m:.2f} m)')
    assert r.resets == 1 and odo.counters.resets == 1
    # Odom continues from the prediction instead of jumping to the wrong match.
    assert np.linalg.norm(r.pose[:3, 3]) < 0.1
    assert r.covariance[0, 0] > 100 * OdometryConfig().position_std_m ** 2


def test_an_empty_revolution_holds_the_pose_and_flags_it() -> None:
    site = SyntheticSite(lambda t: pose())
    odo = LidarOdometry(OdometryConfig(max_num_threads=1))
    odo.register(site.revolution(0.0), T0_NS)
    r = odo.register(site.revolution(0.0)[:20], T0_NS + 100_000_000)
    assert r.status == STATUS_INSUFFICIENT and r.degenerate
    assert r.pose == pytest.approx(np.eye(4))


def test_nan_points_are_counted_and_zero_times_do_not_deskew() -> None:
    pts = SyntheticSite(lambda t: pose()).revolution(0.0)
    pts['time'] = 0.0  # a source without per-point times: KISS-ICP would abort on a 0 span
    pts['x'][:10] = np.nan
    odo = LidarOdometry(OdometryConfig(max_num_threads=1))
    r0 = odo.register(pts, T0_NS)
    r1 = odo.register(pts, T0_NS + 100_000_000)
    assert r0.n_points_invalid == 10 and odo.counters.invalid_points == 20
    assert r1.status == STATUS_OK and r1.pose == pytest.approx(np.eye(4), abs=1e-2)


def test_time_going_backwards_restarts_odom_at_identity() -> None:
    site = SyntheticSite(drive_pose(2.0))
    odo = LidarOdometry(OdometryConfig(max_num_threads=1))
    for k in range(6):
        r = odo.register(site.revolution(k * REVOLUTION_S), T0_NS + k * 100_000_000)
    assert r.pose[0, 3] > 0.3
    r = odo.register(site.revolution(0.0), T0_NS)
    assert r.status == STATUS_RESTARTED and odo.counters.restarts == 1
    assert r.pose == pytest.approx(np.eye(4))


def test_bare_ground_is_flagged_degenerate() -> None:
    site = SyntheticSite(lambda t: pose())
    site._lo, site._hi = site._lo[:0], site._hi[:0]  # nothing but the ground plane
    odo = LidarOdometry(OdometryConfig(max_num_threads=1))
    r = odo.register(site.revolution(0.0), T0_NS)
    assert r.degenerate and r.weakest_constraint < 0.01 and r.status == STATUS_DEGENERATE


def test_the_sampled_observability_matches_the_full_one() -> None:
    from kiss_icp.voxelization import voxel_down_sample
    from ros_cw_safety.odometry.odometry import constraint_eigenvalues

    pts = SyntheticSite(lambda t: pose()).revolution(0.0)
    xyz = voxel_down_sample(np.stack([pts['x'], pts['y'], pts['z']], 1).astype(float), 0.5)
    assert len(xyz) > 1000
    full = constraint_eigenvalues(xyz, max_samples=len(xyz))
    sampled = constraint_eigenvalues(xyz)
    assert sampled == pytest.approx(full, rel=0.15)  # measured 5-8 % apart
    assert min(full) > 0.01  # the synthetic site constrains every direction


def test_excluded_movers_leave_the_registration_input() -> None:
    site = SyntheticSite(lambda t: pose())
    pts = site.revolution(0.0)
    movers = np.array([[8.0, 12.0, 1.5], [-6.0, -9.0, 1.0]])  # on two of the clutter boxes
    plain = LidarOdometry(OdometryConfig(max_num_threads=1)).register(pts, T0_NS, movers)
    excl = LidarOdometry(OdometryConfig(max_num_threads=1, exclude_movers=True)).register(
        pts, T0_NS, movers)
    assert plain.n_points_excluded == 0
    xy = np.stack([pts['x'], pts['y']], 1)
    expected = sum(int((np.hypot(*(xy - m[:2]).T) <= m[2]).sum()) for m in movers)
    assert excl.n_points_excluded == pytest.approx(expected, abs=3)
    assert excl.n_points_excluded > 20


def test_invalid_odometry_config_names_the_field() -> None:
    with pytest.raises(ConfigError, match='min_range_m: must be < max_range_m'):
        OdometryConfig(min_range_m=50.0, max_range_m=40.0)
    with pytest.raises(ConfigError, match='voxel_size_m'):
        OdometryConfig(voxel_size_m=0.0)


def test_the_motion_model_is_a_twist_per_second() -> None:
    # A swing about a centre off the sensor is one twist over any span; a dropped revolution
    # (0.2 s between stamps) is predicted twice as far.
    from ros_cw_safety.odometry.odometry import motion_velocity, velocity_motion

    def at(t: float) -> np.ndarray:  # 0.6 rad/s about a pivot 1 m from the sensor
        yaw = 0.6 * t
        return pose(yaw, 0.8 * math.cos(yaw) - 0.6 * math.sin(yaw),
                    0.8 * math.sin(yaw) + 0.6 * math.cos(yaw))

    short = motion_velocity(relative(at(1.0), at(1.1)), 0.1)
    long = motion_velocity(relative(at(0.9), at(1.2)), 0.3)
    assert short == pytest.approx(long, abs=1e-9)
    assert velocity_motion(short, 0.3) == pytest.approx(relative(at(0.9), at(1.2)), abs=1e-9)
    site = SyntheticSite(drive_pose(1.0))
    # The motion model, not the map: a fixed 0.75 m voxel, whose registration of this synthetic
    # drive converges to within 0.075 m of a correct prediction (a one-revolution one: 0.1 m).
    odo = LidarOdometry(OdometryConfig(max_num_threads=1, voxel_size_m=0.75))
    ref = site.sensor_pose(0.0)
    for k in [*range(8), 9, 10, 12, 13]:
        t0 = k * REVOLUTION_S
        r = odo.register(site.revolution(t0), T0_NS + round(t0 * 1e9))
        assert r.status == STATUS_OK
        assert np.linalg.norm(relative(ref, site.sensor_pose(t0))[:3, 3] - r.pose[:3, 3]) < 0.08
        if k in (9, 12):  # predicted 0.2 m ahead, not one revolution's 0.1 m
            assert r.correction_m < 0.075
    assert r.linear_velocity[0] == pytest.approx(1.0, abs=0.3)
