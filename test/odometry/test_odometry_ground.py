"""Ground-height constraint of the odometry: the height map and the (dz, roll, pitch) fit."""

from __future__ import annotations

import numpy as np
import pytest
from ros_cw_safety.odometry.ground import (
    GroundHeightMap,
    correction_matrix,
    ground_correction,
    ground_mask,
)
from scipy.spatial.transform import Rotation


def _ground_rings(sensor_xy=(0.0, 0.0), z=0.0) -> np.ndarray:
    # Ground points of a level scanner: rings from 8 m to 40 m, every 2 deg.
    az = np.radians(np.arange(0.0, 360.0, 2.0))
    pts = [np.c_[sensor_xy[0] + r * np.cos(az), sensor_xy[1] + r * np.sin(az),
                 np.full(len(az), z)] for r in (8.0, 11.0, 15.0, 22.0, 40.0)]
    return np.concatenate(pts)


def test_a_tilted_and_lowered_scan_is_put_back_on_the_ground() -> None:
    hmap = GroundHeightMap(1.0)
    hmap.update(_ground_rings())
    hmap.update(_ground_rings())
    sensor = np.array([0.0, 0.0, 3.0])
    # The registration's error: 0.5 deg pitch, -0.3 deg roll about the sensor, 8 cm low.
    err = np.eye(4)
    err[:3, :3] = Rotation.from_euler('xy', [-0.3, 0.5], degrees=True).as_matrix()
    err[:3, 3] = sensor - err[:3, :3] @ sensor + [0.0, 0.0, -0.08]
    pts = _ground_rings() @ err[:3, :3].T + err[:3, 3]
    heights, found = hmap.lookup(pts, min_count=2)
    assert found.mean() > 0.9
    x = ground_correction(pts[found], sensor, heights[found], max_residual_m=0.3, min_points=30)
    assert x is not None
    fixed = correction_matrix(x, sensor) @ err
    assert fixed[:3, 3] == pytest.approx(np.zeros(3), abs=0.01)  # the sensor is back at 3 m
    assert np.degrees(Rotation.from_matrix(fixed[:3, :3]).magnitude()) < 0.05
    # The sensor's horizontal position and heading are not the ground's to change.
    corr = correction_matrix(x, sensor)
    assert (corr @ np.r_[sensor, 1.0])[:2] == pytest.approx(sensor[:2], abs=1e-9)


def test_ground_in_one_direction_only_gives_no_correction() -> None:
    hmap = GroundHeightMap(1.0)
    line = np.c_[np.linspace(5.0, 30.0, 200), np.zeros(200), np.zeros(200)]
    hmap.update(line)
    heights, found = hmap.lookup(line)
    # Points along one line: the roll about it is not observable.
    assert ground_correction(line + [0, 0, 0.1], np.array([0.0, 0.0, 3.0]), heights, 0.3,
                             30) is None


def test_changed_ground_beyond_the_gate_is_not_used() -> None:
    hmap = GroundHeightMap(1.0)
    hmap.update(_ground_rings())
    pts = _ground_rings()
    pts[pts[:, 0] > 10.0, 2] -= 1.2  # a pit dug since: its points are not the ground's
    heights, _ = hmap.lookup(pts)
    x = ground_correction(pts, np.array([0.0, 0.0, 3.0]), heights, 0.3, 30)
    assert x == pytest.approx(np.zeros(3), abs=1e-6)


def test_far_cells_are_dropped_and_old_heights_fade() -> None:
    hmap = GroundHeightMap(1.0, max_count=10)
    hmap.update(_ground_rings())
    n = len(hmap)
    hmap.update(np.zeros((0, 3)), origin=np.array([0.0, 0.0, 3.0]), max_range_m=20.0)
    assert 0 < len(hmap) < n
    for _ in range(5):
        hmap.update(np.array([[8.5, 0.5, 0.0]]))
    for _ in range(10):
        hmap.update(np.array([[8.5, 0.5, -1.0]]))  # dug out
    h, found = hmap.lookup(np.array([[8.5, 0.5, 0.0]]))
    assert found[0] and h[0] < -0.6


def test_ground_mask_keeps_walls_and_people_out() -> None:
    ground = _ground_rings(z=-3.0)
    wall = np.c_[np.full(50, 12.0), np.linspace(-0.98, 0.98, 50), np.linspace(-3.0, -1.0, 50)]
    frame = np.concatenate([ground, wall])
    m = ground_mask(frame, frame, 1.0, 0.25)
    assert not m[len(ground):].any()
    assert m[:len(ground)].mean() > 0.9


def test_ground_at_an_objects_foot_is_ground_with_feet() -> None:
    # Bare ground every 0.2 m from 4 m to 14 m ahead, and a wall at x = 12.5 m standing on it:
    # the wall's cells span 2 m, but their lowest points are level with the bare cells before.
    gx, gy = np.meshgrid(np.arange(4.0, 14.0, 0.2), np.arange(-3.0, 3.0, 0.2))
    ground = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, -3.0)]
    wy, wz = np.meshgrid(np.arange(-3.0, 3.0, 0.1), np.arange(-3.0, -1.0, 0.1))
    wall = np.c_[np.full(wy.size, 12.5), wy.ravel(), wz.ravel()]
    frame = np.concatenate([ground, wall])
    foot = (ground[:, 0] >= 12.0) & (ground[:, 0] < 13.0)  # ground in the wall's cells
    plain = ground_mask(frame, ground, 1.0, 0.25)
    assert plain[~foot].all() and not plain[foot].any()
    feet = ground_mask(frame, ground, 1.0, 0.25, feet=True)
    assert feet.all()
    wall_feet = ground_mask(frame, wall, 1.0, 0.25, feet=True)
    assert not wall_feet[wall[:, 2] > -2.75].any()  # above the band: the wall stays
    # A raised object with nothing level around it (a truck bed over a pit) stays whole.
    bed = wall + [0.0, 0.0, 1.5]
    assert not ground_mask(np.concatenate([ground, bed]), bed, 1.0, 0.25, feet=True).any()
