"""
A small VLP-16 ray caster for odometry tests and the benchmark (no ROS, no simulator).

Site: flat ground and axis-aligned boxes (containers, walls, a truck that may drive). The scanner
fires 16 lasers (-15..15 deg) per azimuth step, clockwise, one revolution per 0.1 s; every point is
cast from the sensor pose at its own firing time and expressed in the sensor frame of that time,
so a swing skews the revolution exactly as on the machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from ros_cw_safety.points import POINT_DTYPE

ELEVATIONS_DEG = np.arange(-15.0, 16.0, 2.0)
REVOLUTION_S = 0.1
SENSOR_HEIGHT_M = 2.5
POSE_STEPS = 60

# (centre x, y, z), (size x, y, z): a yard with containers and a building on two sides.
STATIC_BOXES = [
    ((25.0, 0.0, 4.0), (2.0, 30.0, 8.0)),
    ((0.0, 28.0, 3.0), (40.0, 2.0, 6.0)),
    ((-18.0, -12.0, 1.3), (6.0, 2.5, 2.6)),
    ((-15.0, 10.0, 1.3), (2.5, 6.0, 2.6)),
    ((10.0, -18.0, 1.3), (6.0, 2.5, 2.6)),
    ((-30.0, 5.0, 5.0), (2.0, 20.0, 10.0)),
    ((8.0, 12.0, 0.5), (1.0, 1.0, 1.0)),
    ((-6.0, -9.0, 1.0), (0.6, 0.6, 2.0)),
]
# Site clutter (posts, cones, stockpiles, parked plant): the vertical edges that fix yaw.
_rng = np.random.default_rng(7)
for _ in range(40):
    r, a = _rng.uniform(6.0, 22.0), _rng.uniform(0.0, 2 * np.pi)
    w, h = _rng.uniform(0.3, 2.0), _rng.uniform(0.8, 3.0)
    STATIC_BOXES.append(((r * np.cos(a), r * np.sin(a), h / 2), (w, _rng.uniform(0.3, 2.0), h)))



@dataclass
class SyntheticSite:
    """Scene and scanner motion; ``sensor_pose(t)`` is 4x4 site <- sensor at time t (s)."""

    sensor_pose: Callable[[float], np.ndarray]
    movers: list[Callable[[float], tuple[tuple, tuple]]] = field(default_factory=list)
    n_azimuth: int = 600
    noise_m: float = 0.01
    seed: int = 0

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        el = np.radians(ELEVATIONS_DEG)
        # Clockwise from above: azimuth decreases in REP 103's counter-clockwise convention.
        az = -np.arange(self.n_azimuth) * 2 * np.pi / self.n_azimuth
        a, e = np.meshgrid(az, el, indexing='ij')
        self._dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)],
                              -1).reshape(-1, 3)
        self._ring = np.tile(np.arange(16, dtype=np.uint16), self.n_azimuth)
        self._frac = np.repeat(np.arange(self.n_azimuth) / self.n_azimuth, 16)
        lo, hi = [], []
        for c, s in STATIC_BOXES:
            lo.append(np.subtract(c, np.divide(s, 2)))
            hi.append(np.add(c, np.divide(s, 2)))
        self._lo, self._hi = np.array(lo), np.array(hi)

    def revolution(self, t0: float) -> np.ndarray:
        """One revolution starting at ``t0`` s: POINT_DTYPE, sensor frame, time from t0."""
        times = self._frac * REVOLUTION_S
        # Poses at POSE_STEPS instants per revolution (0.1 deg apart at 60 deg/s), each shared
        # by the rays fired in its slot.
        steps = t0 + (np.arange(POSE_STEPS) + 0.5) / POSE_STEPS * REVOLUTION_S
        poses = np.stack([self.sensor_pose(float(t)) for t in steps])
        slot = np.minimum((self._frac * POSE_STEPS).astype(int), POSE_STEPS - 1)
        rot, org = poses[slot, :3, :3], poses[slot, :3, 3]
        d = np.einsum('nij,nj->ni', rot, self._dirs)
        lo, hi = self._lo, self._hi
        if self.movers:
            mlo, mhi = [], []
            for mover in self.movers:
                c, s = mover(t0 + 0.5 * REVOLUTION_S)
                mlo.append(np.subtract(c, np.divide(s, 2)))
                mhi.append(np.add(c, np.divide(s, 2)))
            lo, hi = np.vstack([lo, mlo]), np.vstack([hi, mhi])
        with np.errstate(divide='ignore', invalid='ignore'):
            inv = 1.0 / d
            t1 = (lo[None] - org[:, None]) * inv[:, None]
            t2 = (hi[None] - org[:, None]) * inv[:, None]
        tmin = np.nanmax(np.minimum(t1, t2), axis=2)
        tmax = np.nanmin(np.maximum(t1, t2), axis=2)
        t_box = np.where((tmax >= tmin) & (tmax > 0), np.maximum(tmin, 0.0), np.inf).min(
            axis=1, initial=np.inf)
        with np.errstate(divide='ignore', invalid='ignore'):
            t_ground = np.where(d[:, 2] < -1e-6, -org[:, 2] / d[:, 2], np.inf)
        t = np.minimum(t_box, t_ground)
        hit = np.isfinite(t) & (t < 100.0) & (t > 0.5)
        t = np.where(hit, t, 0.0) + self._rng.normal(0.0, self.noise_m, t.shape)
        p_site = org + d * t[:, None]
        p_sensor = np.einsum('nji,nj->ni', rot, p_site - org)  # R^T (p - o)
        out = np.zeros(int(hit.sum()), dtype=POINT_DTYPE)
        out['x'], out['y'], out['z'] = p_sensor[hit].T
        out['intensity'] = 50.0
        out['ring'] = self._ring[hit]
        out['time'] = times[hit]
        return out


def pose(yaw: float = 0.0, x: float = 0.0, y: float = 0.0, z: float = SENSOR_HEIGHT_M
         ) -> np.ndarray:
    """4x4 pose of a yaw and a position."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:3, 3] = [x, y, z]
    return out


def swing_pose(swing_s: float, offset=(0.8, 0.6)) -> Callable[[float], np.ndarray]:
    """A full 360 deg swing and back (cosine profile, swing_s each way), sensor off the pivot."""

    def at(t: float) -> np.ndarray:
        if t <= swing_s:
            yaw = math.pi * (1 - math.cos(math.pi * t / swing_s))
        else:
            tb = min(t - swing_s, swing_s)
            yaw = 2 * math.pi - math.pi * (1 - math.cos(math.pi * tb / swing_s))
        c, s = math.cos(yaw), math.sin(yaw)
        return pose(yaw, c * offset[0] - s * offset[1], s * offset[0] + c * offset[1])

    return at


def drive_pose(speed_mps: float, yaw_rate: float = 0.0) -> Callable[[float], np.ndarray]:
    """Driving straight along x (optionally turning), starting at the origin."""

    def at(t: float) -> np.ndarray:
        return pose(yaw_rate * t, speed_mps * t, 0.0)

    return at


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """inv(a) @ b."""
    return np.linalg.inv(a) @ b


def yaw_of(p: np.ndarray) -> float:
    """Yaw of a 4x4 pose, rad."""
    return math.atan2(p[1, 0], p[0, 0])
