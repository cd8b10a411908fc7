"""
Ground-height constraint of the odometry: z, roll and pitch from the ground (pure numpy).

KISS-ICP registers point to point. Over bare ground a level scanner sees concentric rings that
move with it, so the ground either pins the travel (rings match rings: a 24 m drive is followed
by 0 m) or, thinned out, leaves roll, pitch and z to the sparse vertical structure, where they
drift (measured on the simulated site: pitch +2 deg and z -0.5 m after 24 m of travel). As in
LeGO-LOAM's two-step registration, the ground fixes the three degrees of freedom it observes:
a height map of the ground in the odometry's map frame (mean z per horizontal cell), and per
revolution a robust least-squares fit of (dz, roll, pitch) about the sensor that puts the
revolution's ground points on it. x, y and yaw stay KISS-ICP's.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

_KEY_SCALE = 2_000_003


def _keys(xy: np.ndarray, cell_m: float) -> np.ndarray:
    k = np.floor(xy / cell_m).astype(np.int64)
    return k[:, 0] * _KEY_SCALE + k[:, 1]


def ground_mask(frame: np.ndarray, points: np.ndarray, cell_m: float,
                band_m: float, feet: bool = False) -> np.ndarray:
    """
    Which of ``points`` are ground-like (both (N, 3), the same frame).

    Ground-like: in a ``cell_m`` column of ``frame`` whose points span less than ``band_m`` in
    height (bare ground: a wall, a person or a truck side spans more), and within ``band_m`` of
    the column's lowest point. With ``feet``, also the ground at the foot of an object: in a
    column that spans more, but whose lowest point is level (``band_m``) with a bare-ground
    neighbour, the points within ``band_m`` of that lowest point (and an object's lowest
    ``band_m`` with them).
    """
    return ground_masks(frame, [points], cell_m, band_m, [feet])[0]


_NEIGHBOURS = np.array([dx * _KEY_SCALE + dy for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                        if dx or dy], dtype=np.int64)


def ground_masks(frame: np.ndarray, point_sets: list[np.ndarray], cell_m: float,
                 band_m: float, feet: list[bool] | None = None) -> list[np.ndarray]:
    """``ground_mask`` of several point sets against one ``frame`` (its columns once)."""
    feet = [False] * len(point_sets) if feet is None else list(feet)
    if not len(frame):
        return [np.zeros(len(p), dtype=bool) for p in point_sets]
    cells, inv = np.unique(_keys(frame[:, :2], cell_m), return_inverse=True)
    lo = np.full(len(cells), np.inf)
    hi = np.full(len(cells), -np.inf)
    np.minimum.at(lo, inv, frame[:, 2])
    np.maximum.at(hi, inv, frame[:, 2])
    flat = hi - lo < band_m
    footed = flat
    if any(feet):
        # The ground rings at a wall's or a truck's foot move with the scanner like bare
        # ground; kept in the ICP source they pin a travel at its prediction.
        nb = cells[:, None] + _NEIGHBOURS
        j = np.clip(np.searchsorted(cells, nb), 0, len(cells) - 1)
        level = (cells[j] == nb) & flat[j] & (np.abs(lo[j] - lo[:, None]) < band_m)
        footed = flat | level.any(axis=1)
    out = []
    for points, with_feet in zip(point_sets, feet, strict=True):
        if not len(points):
            out.append(np.zeros(0, dtype=bool))
            continue
        sk = _keys(points[:, :2], cell_m)
        j = np.clip(np.searchsorted(cells, sk), 0, len(cells) - 1)
        ground = footed if with_feet else flat
        out.append((cells[j] == sk) & ground[j] & (points[:, 2] - lo[j] < band_m))
    return out


class GroundHeightMap:
    """Mean ground height per horizontal cell, in the odometry's map frame."""

    def __init__(self, cell_m: float, max_count: int = 50) -> None:
        self.cell_m = float(cell_m)
        self.max_count = int(max_count)  # older heights fade: a pit being dug changes the ground
        self.clear()

    def clear(self) -> None:
        """Forget the ground."""
        self._keys = np.zeros(0, dtype=np.int64)
        self._sum = np.zeros(0)
        self._count = np.zeros(0)

    def __len__(self) -> int:
        return len(self._keys)

    def lookup(self, xyz: np.ndarray, min_count: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Ground height under each point (map frame) and whether the map has that cell."""
        if not len(self._keys) or not len(xyz):
            return np.zeros(len(xyz)), np.zeros(len(xyz), dtype=bool)
        k = _keys(xyz[:, :2], self.cell_m)
        j = np.clip(np.searchsorted(self._keys, k), 0, len(self._keys) - 1)
        found = (self._keys[j] == k) & (self._count[j] >= min_count)
        return self._sum[j] / np.maximum(self._count[j], 1e-9), found

    def update(self, xyz: np.ndarray, origin: np.ndarray | None = None,
               max_range_m: float = np.inf) -> None:
        """Add ground points (map frame); drop cells beyond ``max_range_m`` of ``origin``."""
        if len(xyz):
            k = _keys(xyz[:, :2], self.cell_m)
            keys = np.concatenate([self._keys, k])
            sums = np.concatenate([self._sum, xyz[:, 2]])
            counts = np.concatenate([self._count, np.ones(len(k))])
            self._keys, inv = np.unique(keys, return_inverse=True)
            self._sum = np.bincount(inv, sums, len(self._keys))
            self._count = np.bincount(inv, counts, len(self._keys))
            over = self._count > self.max_count
            scale = self.max_count / self._count[over]
            self._sum[over] *= scale
            self._count[over] *= scale
        if origin is not None and np.isfinite(max_range_m) and len(self._keys):
            cx = np.floor_divide(self._keys + _KEY_SCALE // 2, _KEY_SCALE)
            cy = self._keys - cx * _KEY_SCALE
            centres = (np.stack([cx, cy], axis=1) + 0.5) * self.cell_m
            keep = np.sum((centres - origin[:2]) ** 2, axis=1) <= max_range_m ** 2
            self._keys, self._sum, self._count = (self._keys[keep], self._sum[keep],
                                                  self._count[keep])


def ground_correction(points_map: np.ndarray, sensor_xyz: np.ndarray, heights: np.ndarray,
                      max_residual_m: float, min_points: int,
                      iterations: int = 3) -> np.ndarray | None:
    """
    (dz, rx, ry) that best puts ``points_map`` (ground points, map frame) on ``heights``.

    The correction is a rotation (rx, ry rad about map x and y) about ``sensor_xyz`` and a
    vertical shift dz; residuals beyond ``max_residual_m`` are not used (a changed ground, a
    mislabelled point), the rest Huber-weighted. None when fewer than ``min_points`` remain or
    the points do not span both horizontal directions (tilt unobservable).
    """
    q = points_map - sensor_xyz
    r = points_map[:, 2] - heights
    # z of the corrected point: z + dz + rx * qy - ry * qx = height
    a = np.stack([np.ones(len(q)), q[:, 1], -q[:, 0]], axis=1)
    x = np.zeros(3)
    huber = max(0.25 * max_residual_m, 1e-3)
    for _ in range(iterations):
        res = r + a @ x
        use = np.abs(res) < max_residual_m
        if int(use.sum()) < min_points:
            return None
        w = np.minimum(1.0, huber / np.maximum(np.abs(res[use]), 1e-12))
        au = a[use] * w[:, None]
        h = a[use].T @ au
        # Lever arms: the tilt is observable when the points spread both ways around the sensor.
        if np.linalg.eigvalsh(h[1:, 1:] / max(float(h[0, 0]), 1e-9))[0] < 1.0:
            return None
        x = np.linalg.solve(h, -(au.T @ r[use]))
    return x


def correction_matrix(x: np.ndarray, sensor_xyz: np.ndarray) -> np.ndarray:
    """4x4 map <- map of a ``ground_correction`` (rotation about the sensor, then dz)."""
    out = np.eye(4)
    rot = Rotation.from_rotvec([x[1], x[2], 0.0]).as_matrix()
    out[:3, :3] = rot
    out[:3, 3] = sensor_xyz - rot @ sensor_xyz + [0.0, 0.0, x[0]]
    return out
