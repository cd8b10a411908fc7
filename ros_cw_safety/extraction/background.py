"""
Static versus moving: an occupancy memory of the site in the odom frame.

For a fixed scanner odom == velodyne and this is the papers' background model; on a moving
machine the points are placed with the odometry pose first, so the map stays aligned while the
cab swings. Each voxel keeps an occupancy time (seconds, decaying with ``time_constant_s``);
a voxel occupied continuously for ``static_after_s`` is static, and a candidate most of whose
voxels are static does not move (a parked truck, cones, a spoil heap).

Workers and the bucket are never written into the map: a worker who stands still for minutes
remains a moving object (an agent), and the static map cannot swallow him.

Weak worker candidates (low, or on one ring only: a cone, a rope between posts, a crouching
person) are written into it, and one that has stood still for ``static_after_s`` becomes
static, unless a confident worker (upright, on several rings) stood on that ground within
``agent_memory_s``: the map keeps, per ground column, when an agent was last there. So a cone
or a rope is static after a few seconds, but a person who walked in and crouched to work stays
a worker however long he stays down.
"""

from __future__ import annotations

import numpy as np
from ros_cw_safety.extraction.config import BackgroundConfig


class StaticMap:
    """Dense voxel grid of decaying occupancy time around the odom origin."""

    def __init__(self, cfg: BackgroundConfig) -> None:
        self.cfg = cfg
        self._nxy = int(np.ceil(cfg.extent_m / cfg.voxel_size_m))
        self._nz = int(np.ceil(cfg.height_m / cfg.voxel_size_m))
        n = self._nxy * self._nxy * self._nz
        self._score = np.zeros(n, dtype=np.float32)
        self._last_s = np.zeros(n, dtype=np.float32)
        self._agent_s = np.full(self._nxy * self._nxy, -np.inf, dtype=np.float32)
        self._t0_ns: int | None = None
        self._prev_ns: int | None = None
        tau = cfg.time_constant_s
        self.threshold_s = float(tau * (1.0 - np.exp(-cfg.static_after_s / tau)))

    def reset(self) -> None:
        """Forget everything (a new site, or the odometry was reset)."""
        self._score[:] = 0.0
        self._last_s[:] = 0.0
        self._agent_s[:] = -np.inf
        self._t0_ns = self._prev_ns = None

    def _index(self, xyz_odom: np.ndarray) -> np.ndarray:
        v = self.cfg.voxel_size_m
        half_xy = self._nxy // 2
        half_z = self._nz // 2
        ix = np.floor(xyz_odom[:, 0] / v).astype(np.int64) + half_xy
        iy = np.floor(xyz_odom[:, 1] / v).astype(np.int64) + half_xy
        iz = np.floor(xyz_odom[:, 2] / v).astype(np.int64) + half_z
        inside = ((ix >= 0) & (ix < self._nxy) & (iy >= 0) & (iy < self._nxy)
                  & (iz >= 0) & (iz < self._nz))
        return np.where(inside, (ix * self._nxy + iy) * self._nz + iz, -1)

    def _column(self, xyz_odom: np.ndarray) -> np.ndarray:
        v = self.cfg.voxel_size_m
        half = self._nxy // 2
        ix = np.floor(xyz_odom[:, 0] / v).astype(np.int64) + half
        iy = np.floor(xyz_odom[:, 1] / v).astype(np.int64) + half
        inside = (ix >= 0) & (ix < self._nxy) & (iy >= 0) & (iy < self._nxy)
        return np.where(inside, ix * self._nxy + iy, -1)

    def mark_agents(self, xyz_odom: np.ndarray, stamp_ns: int) -> None:
        """Remember that confident workers (points (N, 3) in odom) stand here now."""
        col = self._column(xyz_odom)
        col = col[col >= 0]
        if col.size == 0:
            return
        # The columns around too: a person's footprint shifts as he crouches or turns.
        n = self._nxy
        ix, iy = col // n, col % n
        now = self._now_s(stamp_ns)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                jx, jy = ix + dx, iy + dy
                ok = (jx >= 0) & (jx < n) & (jy >= 0) & (jy < n)
                self._agent_s[jx[ok] * n + jy[ok]] = now

    def agent_recent(self, xyz_odom: np.ndarray, stamp_ns: int) -> np.ndarray:
        """Per point (N,) bool: a confident worker stood on its column within agent_memory_s."""
        col = self._column(xyz_odom)
        out = np.zeros(col.shape[0], dtype=bool)
        ok = col >= 0
        out[ok] = self._now_s(stamp_ns) - self._agent_s[col[ok]] <= self.cfg.agent_memory_s
        return out

    def _now_s(self, stamp_ns: int) -> float:
        if self._t0_ns is None:
            self._t0_ns = stamp_ns
        return (stamp_ns - self._t0_ns) * 1e-9

    def static_mask(self, xyz_odom: np.ndarray, stamp_ns: int) -> np.ndarray:
        """Per point (N,) bool: its voxel is static at ``stamp_ns``."""
        idx = self._index(xyz_odom)
        now = self._now_s(stamp_ns)
        inside = idx >= 0
        out = np.zeros(idx.shape[0], dtype=bool)
        j = idx[inside]
        score = self._score[j] * np.exp(-(now - self._last_s[j]) / self.cfg.time_constant_s)
        out[inside] = score >= self.threshold_s
        return out

    def update(self, xyz_odom: np.ndarray, stamp_ns: int) -> None:
        """Add one revolution's occupied voxels (points (N, 3) in odom)."""
        now = self._now_s(stamp_ns)
        dt = 0.1 if self._prev_ns is None else (stamp_ns - self._prev_ns) * 1e-9
        self._prev_ns = stamp_ns
        dt = float(np.clip(dt, 0.01, 1.0))
        idx = self._index(xyz_odom)
        j = np.unique(idx[idx >= 0])
        decay = np.exp(-(now - self._last_s[j]) / self.cfg.time_constant_s)
        self._score[j] = self._score[j] * decay + dt
        self._last_s[j] = now


def transform(xyz: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Points (N, 3) moved by a 4x4 pose (odom <- velodyne)."""
    return xyz @ pose[:3, :3].T.astype(xyz.dtype) + pose[:3, 3].astype(xyz.dtype)
