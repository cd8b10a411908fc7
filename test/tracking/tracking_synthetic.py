"""Synthetic detection sequences for the tracker tests and benchmark (no ROS)."""

from __future__ import annotations

import numpy as np
from ros_cw_safety.contract import CANDIDATE_DTYPE, CLASS_WORKER

REVOLUTION_NS = 100_000_000
T0_NS = 1_700_000_000_000_000_000


def candidates(rows: list[tuple]) -> np.ndarray:
    """
    Candidate table from rows (x, y[, height_m[, object_class[, size_xy]]]), sensor/odom frame.

    The box is centred on the centroid; z is half the height (ground at z = 0).
    """
    out = np.zeros(len(rows), dtype=CANDIDATE_DTYPE)
    for i, row in enumerate(rows):
        x, y = row[0], row[1]
        h = row[2] if len(row) > 2 else 1.75
        k = row[3] if len(row) > 3 else CLASS_WORKER
        half = (row[4] if len(row) > 4 else 0.5) / 2
        out[i] = (i, k, 0, x, y, h / 2, x - half, y - half, 0.0, x + half, y + half, h, h, 0.0,
                  np.hypot(x, y), 0.3, 100)
    return out


def stamp(k: int) -> int:
    """Stamp of revolution ``k`` (10 Hz)."""
    return T0_NS + k * REVOLUTION_NS


def yaw_pose(yaw_rad: float, tx: float = 0.0, ty: float = 0.0) -> np.ndarray:
    """4x4 pose (odom <- sensor) of a yaw and a horizontal translation."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    pose = np.eye(4)
    pose[:2, :2] = [[c, -s], [s, c]]
    pose[:2, 3] = [tx, ty]
    return pose


def to_sensor(xy_odom: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Odom points (n, 2) seen in the sensor frame of ``pose``."""
    rot, t = pose[:2, :2], pose[:2, 3]
    return (np.asarray(xy_odom, float) - t) @ rot
