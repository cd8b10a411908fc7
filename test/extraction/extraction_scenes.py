"""
Small analytic VLP-16 scenes with ground truth for the extraction tests and benchmark.

A VLP-16 (16 rings, -15..15 deg, 0.2 deg columns) ray-cast against a terrain height field
(flat, optional ramp and pit) and boxes (workers, a bucket, a truck, cones). Truth per point:
0 terrain, k >= 1 the box with id k. Until the project's simulator lands this keeps the
accuracy tests independent of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ros_cw_safety.points import POINT_DTYPE

ELEVATIONS_DEG = np.arange(-15.0, 16.0, 2.0)  # ring 0..15


@dataclass
class Box:
    """An upright box standing at (x, y) with its bottom at ``z0`` (world, m)."""

    x: float
    y: float
    sx: float
    sy: float
    sz: float
    yaw: float = 0.0
    z0: float | None = None  # None: on the terrain
    kind: str = 'worker'


@dataclass
class Scene:
    """Terrain + boxes seen by a sensor at ``sensor_height_m`` above the world origin."""

    sensor_height_m: float = 2.0
    ramp: tuple[float, float, float, float, float] | None = None  # x0, x1, y0, y1, slope deg
    pit: tuple[float, float, float, float, float] | None = None  # x0, x1, y0, y1, depth
    boxes: list[Box] = field(default_factory=list)
    max_range_m: float = 100.0

    def terrain(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Terrain height (world z) at x, y."""
        z = np.zeros(np.broadcast(x, y).shape)
        if self.ramp is not None:
            x0, x1, y0, y1, deg = self.ramp
            inside = (x >= x0) & (y >= y0) & (y <= y1)
            z = np.where(inside, np.tan(np.radians(deg)) * (np.minimum(x, x1) - x0), z)
        if self.pit is not None:
            x0, x1, y0, y1, depth = self.pit
            inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
            z = np.where(inside, -depth, z)
        return z


def _rays(columns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    az = np.radians(np.arange(columns) * 360.0 / columns)
    el = np.radians(ELEVATIONS_DEG)
    ring = np.repeat(np.arange(16), columns)
    azs = np.tile(az, 16)
    els = np.repeat(el, columns)
    d = np.stack([np.cos(els) * np.cos(azs), np.cos(els) * np.sin(azs), np.sin(els)], axis=1)
    return d, ring, azs


_TERRAIN_CACHE: dict = {}


def _terrain_hits(scene: Scene, d: np.ndarray) -> np.ndarray:
    key = (scene.sensor_height_m, scene.ramp, scene.pit, scene.max_range_m, d.shape[0])
    if key in _TERRAIN_CACHE:
        return _TERRAIN_CACHE[key]
    h = scene.sensor_height_m
    t = np.full(d.shape[0], np.inf)
    if scene.ramp is None and scene.pit is None:
        down = d[:, 2] < 0
        t[down] = h / -d[down, 2]
    else:
        steps = np.arange(0.3, scene.max_range_m, 0.2)
        for s in range(0, d.shape[0], 4096):
            dd = d[s:s + 4096]
            px = dd[:, None, 0] * steps
            py = dd[:, None, 1] * steps
            pz = h + dd[:, None, 2] * steps
            below = pz <= scene.terrain(px, py)
            anyb = below.any(axis=1)
            k = np.argmax(below, axis=1)
            lo = np.where(k > 0, steps[np.maximum(k - 1, 0)], 0.0)
            hi = steps[k]
            for _ in range(12):
                mid = 0.5 * (lo + hi)
                under = h + dd[:, 2] * mid <= scene.terrain(dd[:, 0] * mid, dd[:, 1] * mid)
                hi = np.where(under, mid, hi)
                lo = np.where(under, lo, mid)
            t[s:s + 4096] = np.where(anyb, hi, np.inf)
    _TERRAIN_CACHE[key] = t
    return t


def _box_hits(scene: Scene, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t_best = np.full(d.shape[0], np.inf)
    who = np.zeros(d.shape[0], dtype=np.int32)
    origin = np.array([0.0, 0.0, scene.sensor_height_m])
    for k, b in enumerate(scene.boxes, start=1):
        z0 = float(scene.terrain(np.array(b.x), np.array(b.y))) if b.z0 is None else b.z0
        c, s = np.cos(-b.yaw), np.sin(-b.yaw)
        o = origin - np.array([b.x, b.y, z0 + b.sz / 2])
        ol = np.array([c * o[0] - s * o[1], s * o[0] + c * o[1], o[2]])
        dl = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
        half = np.array([b.sx, b.sy, b.sz]) / 2
        with np.errstate(divide='ignore', invalid='ignore'):
            t1 = (-half - ol) / dl
            t2 = (half - ol) / dl
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (tmax >= tmin) & (tmax > 0) & (tmin > 0) & (tmin < t_best)
        t_best = np.where(hit, tmin, t_best)
        who = np.where(hit, k, who)
    return t_best, who


def revolution(scene: Scene, *, columns: int = 1800, noise_m: float = 0.015,
               dropout: float = 0.02, seed: int = 0, dual: bool = False
               ) -> tuple[np.ndarray, np.ndarray]:
    """
    One revolution: (points (N,) POINT_DTYPE in the sensor frame, truth (N,) int32).

    Truth 0 = terrain, k = box k (1-based in ``scene.boxes``). ``dual`` doubles every
    return (last + strongest, slightly apart) as a dual-return revolution would.
    """
    rng = np.random.default_rng(seed)
    d, ring, az = _rays(columns)
    tt = _terrain_hits(scene, d)
    tb, who = _box_hits(scene, d)
    t = np.minimum(tt, tb)
    t = np.where(np.isfinite(t), t, 0.0)
    truth = np.where(tb < tt, who, 0)
    keep = (t > 0) & (t <= scene.max_range_m) & (rng.random(t.shape[0]) >= dropout)
    t = t + rng.normal(0.0, noise_m, t.shape[0])
    p = d * t[:, None]
    pts = np.zeros(int(keep.sum()), dtype=POINT_DTYPE)
    pts['x'], pts['y'], pts['z'] = p[keep, 0], p[keep, 1], p[keep, 2]
    pts['intensity'] = 50.0
    pts['ring'] = ring[keep]
    pts['return_type'] = 1
    pts['time'] = (az[keep] / (2 * np.pi) * 0.1).astype(np.float32)
    tr = truth[keep].astype(np.int32)
    if dual:
        second = pts.copy()
        for f in ('x', 'y', 'z'):
            second[f] += rng.normal(0.0, 0.005, second.shape[0]).astype(np.float32)
        second['return_type'] = 2
        pts = np.concatenate([pts, second])
        tr = np.concatenate([tr, tr])
    return pts, tr


def worker(x: float, y: float, crouch: bool = False, yaw: float = 0.0) -> Box:
    """A standing (0.45 x 0.3 x 1.75 m) or crouching (0.55 x 0.6 x 1.0 m) worker."""
    if crouch:
        return Box(x, y, 0.55, 0.6, 1.0, yaw, kind='crouching')
    return Box(x, y, 0.45, 0.3, 1.75, yaw, kind='worker')
