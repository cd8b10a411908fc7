"""
Static versus moving: an occupancy memory of the site in the odom frame.

For a fixed scanner odom == velodyne and this is the papers' background model; on a moving
machine the points are placed with the odometry pose first, so the map stays aligned while the
cab swings. Each voxel keeps an occupancy time (seconds, decaying with ``time_constant_s``);
a voxel occupied continuously for ``static_after_s`` is static, and a candidate most of whose
voxels are static does not move (a parked truck, cones, a spoil heap).

Confident workers and the bucket are never written into the map: a worker who stands still
for minutes remains a moving object (an agent), and the static map cannot swallow him. Nor are
weak candidates shaped like a crouching person (extraction.pipeline): keeping still does not
make background of one who never stood up. A confident worker candidate lying mostly in voxels
learned from other candidates (a piece of a parked truck) is static, unless a confident
worker's centroid was near it within ``agent_memory_s``.

Weak worker candidates (low, or on one ring only: a cone, a rope between posts, a crouching
person) are written into it, and one that has stood still for ``static_after_s`` becomes
static, unless a confident worker (upright, on several rings) stood on that ground within
``agent_memory_s``: the map keeps, per ground column, when an agent was last there (in two
revolutions running: one revolution's false worker marks nothing). So a cone
or a rope is static after a few seconds, but a person who walked in and crouched to work stays
a worker however long he stays down.

A swinging scanner's lowest laser cuts a rope between posts at a different point in every
revolution, so no voxel of it is occupied for long: the static voxels never see it. The map
keeps a second, thin-object memory per ground column (when a one-ring hit last landed there);
a one-ring weak candidate whose line is continued by remembered thin hits over more than a
person's width (a rope, a rail, a barrier tape) is static. A crouching person's own hits pile
up around him, not along a line beyond him, and a person who walked in upright is protected by the
agent memory as above.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from ros_cw_safety.extraction.config import BackgroundConfig

# The nine ground columns round a column (mark_agents).
_AROUND_X = np.repeat(np.arange(-1, 2), 3)
_AROUND_Y = np.tile(np.arange(-1, 2), 3)
# The columns either side of a voxel's (hold_occluded).
_FIVE_COLUMNS = np.arange(-2, 3)
# Two confident workers' centroids this close in successive revolutions are one person
# (walking at 2 m/s he moves 0.2 m a revolution).
_CONFIRM_M = 0.6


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
        # When a confident worker was last on a column, confirmed or not (mark_agents_at).
        self._agent_seen_s = np.full(self._nxy * self._nxy, -np.inf, dtype=np.float32)
        self._thin_s = np.full(self._nxy * self._nxy, -np.inf, dtype=np.float32)
        # Where confident workers' centroids were (odom x, y, time s, confirmed 0/1): finer
        # than the columns (see mark_agent_centres).
        self._agent_xyt = np.zeros((0, 4), dtype=np.float32)
        # Voxels of small objects (cones, posts) whose memory is kept while something hides
        # them; see hold_occluded.
        self._small = np.zeros(0, dtype=np.int64)
        self._t0_ns: int | None = None
        self._prev_ns: int | None = None
        tau = cfg.time_constant_s
        self.threshold_s = float(tau * (1.0 - np.exp(-cfg.static_after_s / tau)))

    def reset(self) -> None:
        """Forget everything (a new site, or the odometry was reset)."""
        self._score[:] = 0.0
        self._last_s[:] = 0.0
        self._agent_s[:] = -np.inf
        self._agent_seen_s[:] = -np.inf
        self._thin_s[:] = -np.inf
        self._agent_xyt = np.zeros((0, 4), dtype=np.float32)
        # Voxels of small objects (cones, posts) whose memory is kept while something hides
        # them; see hold_occluded.
        self._small = np.zeros(0, dtype=np.int64)
        self._t0_ns = self._prev_ns = None

    def locate(self, xyz_odom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Voxel and ground column (N,) int64 of points (N, 3) in odom (-1: outside the map).

        The ``*_at`` methods take these, so that a revolution's points are located once for
        all the questions asked of the map.
        """
        v = self.cfg.voxel_size_m
        nxy, nz = self._nxy, self._nz
        # int32 voxel coordinates (float to int64 conversion is three times slower); a
        # coordinate beyond int32 converts to the minimum (or saturates): outside either way.
        ix = np.floor(xyz_odom[:, 0] / v).astype(np.int32) + np.int32(nxy // 2)
        iy = np.floor(xyz_odom[:, 1] / v).astype(np.int32) + np.int32(nxy // 2)
        iz = np.floor(xyz_odom[:, 2] / v).astype(np.int32) + np.int32(nz // 2)
        inside = (ix >= 0) & (ix < nxy) & (iy >= 0) & (iy < nxy)
        col = np.where(inside, ix * np.int32(nxy) + iy, -1).astype(np.int64)
        inside &= (iz >= 0) & (iz < nz)
        return np.where(inside, col * nz + iz, -1), col

    def _index(self, xyz_odom: np.ndarray) -> np.ndarray:
        return self.locate(xyz_odom)[0]

    def _column(self, xyz_odom: np.ndarray) -> np.ndarray:
        return self.locate(xyz_odom)[1]

    def mark_agents(self, xyz_odom: np.ndarray, stamp_ns: int) -> None:
        """Remember that confident workers (points (N, 3) in odom) stand here now."""
        self.mark_agents_at(self._column(xyz_odom), stamp_ns)

    def mark_agents_at(self, col: np.ndarray, stamp_ns: int) -> None:
        """
        :meth:`mark_agents` for the ground columns of the points (see :meth:`locate`).

        A column becomes an agent's once confident workers were on it in two revolutions at
        most ``max_gap_s`` apart: a person is there in every revolution, but one revolution's
        false worker (a window onto a parked truck's side between the arm's pieces, while the
        map is still learning it) would otherwise protect what shows there for
        ``agent_memory_s`` (fixed_site: pieces of the truck's side as workers minutes later).
        """
        col = col[col >= 0]
        if col.size == 0:
            return
        # The columns around too: a person's footprint shifts as he crouches or turns. All
        # nine offsets at once (every one is written the same time; duplicates read and write
        # the same values).
        n = self._nxy
        jx = (col // n)[:, None] + _AROUND_X
        jy = (col % n)[:, None] + _AROUND_Y
        ok = (jx >= 0) & (jx < n) & (jy >= 0) & (jy < n)
        j = (jx * n + jy)[ok]
        now = self._now_s(stamp_ns)
        seen = self._agent_seen_s[j]
        again = (seen < now) & (now - seen <= self.cfg.max_gap_s)
        self._agent_s[j[again]] = now
        self._agent_seen_s[j] = now

    def agent_recent(self, xyz_odom: np.ndarray, stamp_ns: int) -> np.ndarray:
        """Per point (N,) bool: a confident worker stood on its column within agent_memory_s."""
        return self.agent_recent_at(self._column(xyz_odom), stamp_ns)

    def agent_recent_at(self, col: np.ndarray, stamp_ns: int) -> np.ndarray:
        """:meth:`agent_recent` for the ground columns of the points (see :meth:`locate`)."""
        out = np.zeros(col.shape[0], dtype=bool)
        ok = col >= 0
        out[ok] = self._now_s(stamp_ns) - self._agent_s[col[ok]] <= self.cfg.agent_memory_s
        return out

    @property
    def tracks_small(self) -> bool:
        """Small-object voxels are tracked (hold_occluded has work to do)."""
        return self._small.size > 0

    def track_small(self, xyz_odom: np.ndarray) -> None:
        """Keep the voxels of these points (a small static-looking object) occlusion-aware."""
        self.track_small_at(self._index(xyz_odom))

    def track_small_at(self, vox: np.ndarray) -> None:
        """:meth:`track_small` for the voxels of the points (see :meth:`locate`)."""
        self._small = np.union1d(self._small, vox[vox >= 0])

    def hold_occluded(self, range_image_m: np.ndarray, pose: np.ndarray | None,
                      stamp_ns: int) -> None:
        """
        Keep the memory of tracked small-object voxels hidden behind something this revolution.

        ``range_image_m`` (16, W) is the revolution's range per pixel (inf where no return),
        ``pose`` odom <- velodyne (None: identity). A tracked voxel not hit now whose pixels
        return from well in front of it is hidden (a worker walking past a cone): its
        occupancy is held instead of decaying. Voxels not hit for ``3 x time_constant_s``
        are dropped from the tracking.
        """
        self.hold_occluded_at(lambda r, c: range_image_m[r, c], range_image_m.shape[1], pose,
                              stamp_ns)

    def hold_occluded_at(self, range_at: Callable[[np.ndarray, np.ndarray], np.ndarray],
                         width: int, pose: np.ndarray | None, stamp_ns: int) -> None:
        """
        :meth:`hold_occluded` with the range image as ``range_at(rows, cols)``.

        The range at the pixels asked (``width`` columns; inf where no return): only the few
        pixels round the tracked voxels are looked at, not the whole image built.
        """
        if self._small.size == 0:
            return
        now = self._now_s(stamp_ns)
        j = self._small
        j = j[now - self._last_s[j] < 3.0 * self.cfg.time_constant_s]
        self._small = j
        j = j[self._last_s[j] < now]
        if j.size == 0:
            return
        v = self.cfg.voxel_size_m
        nz, nxy = self._nz, self._nxy
        iz = j % nz
        ixy = j // nz
        # Voxel centres as columns (fewer calls than an (n, 3) array for these few voxels).
        cx = (ixy // nxy - nxy // 2 + 0.5) * v
        cy = (ixy % nxy - nxy // 2 + 0.5) * v
        cz = (iz - nz // 2 + 0.5) * v
        if pose is not None:
            cx, cy, cz = ((np.stack([cx, cy, cz], axis=1) - pose[:3, 3]) @ pose[:3, :3]).T
        r = np.sqrt(cx * cx + cy * cy + cz * cz)
        w = width
        col = ((np.arctan2(cy, cx) * (w / (2.0 * np.pi))).astype(np.int64)) % w
        elev = np.degrees(np.arctan2(cz, np.hypot(cx, cy)))
        row = np.clip(np.round((elev + 15.0) / 2.0), 0, 15).astype(np.int64)
        # The voxel spans a few columns: hidden when the nearest return over them is well in
        # front of it (the five columns looked up at once).
        cols = (col[:, None] + _FIVE_COLUMNS) % w
        near = range_at(row[:, None], cols).min(axis=1)
        hidden = j[near < r - 2.0 * v]
        # Held: the time it was hidden does not count against it.
        self._last_s[hidden] = now

    def mark_agent_centres(self, xy_odom: np.ndarray, stamp_ns: int) -> None:
        """
        Remember where confident workers' centroids (K, 2) in odom are now.

        A centroid is confirmed by another within ``_CONFIRM_M`` of it in another revolution
        at most ``max_gap_s`` apart (a person is there in every revolution); one left
        unconfirmed for longer was one revolution's false worker (a window onto a truck's side
        while the map is still learning it) and protects nothing (:meth:`agent_near`).
        """
        now = self._now_s(stamp_ns)
        a = self._agent_xyt[self._agent_xyt[:, 2] >= now - self.cfg.agent_memory_s]
        xy = np.asarray(xy_odom, dtype=np.float32).reshape(-1, 2)
        new = np.column_stack([xy, np.full(xy.shape[0], now), np.zeros(xy.shape[0])]
                              ).astype(np.float32)
        recent = np.flatnonzero((a[:, 2] < now) & (a[:, 2] >= now - self.cfg.max_gap_s))
        if recent.size and xy.shape[0]:
            close = np.hypot(xy[:, None, 0] - a[recent, 0][None, :],
                             xy[:, None, 1] - a[recent, 1][None, :]) <= _CONFIRM_M
            new[:, 3] = close.any(axis=1)
            a[recent[close.any(axis=0)], 3] = 1.0
        self._agent_xyt = np.vstack([a, new])

    def agent_near(self, xy_odom: np.ndarray, stamp_ns: int, radius_m: float) -> bool:
        """
        A confident worker's centroid was within ``radius_m`` of ``xy_odom`` (2,).

        Within ``agent_memory_s``: confirmed ones, or ones still young enough (``max_gap_s``)
        to be.
        """
        a = self._agent_xyt
        if a.shape[0] == 0:
            return False
        now = self._now_s(stamp_ns)
        near = np.hypot(a[:, 0] - xy_odom[0], a[:, 1] - xy_odom[1]) <= radius_m
        counts = (a[:, 3] > 0) | (a[:, 2] >= now - self.cfg.max_gap_s)
        return bool(np.any(near & counts & (a[:, 2] >= now - self.cfg.agent_memory_s)))

    def mark_thin(self, xyz_odom: np.ndarray, stamp_ns: int) -> None:
        """Remember one-ring hits (points (N, 3) in odom) of this revolution."""
        self.mark_thin_at(self._column(xyz_odom), stamp_ns)

    def mark_thin_at(self, col: np.ndarray, stamp_ns: int) -> None:
        """:meth:`mark_thin` for the ground columns of the points (see :meth:`locate`)."""
        self._thin_s[col[col >= 0]] = self._now_s(stamp_ns)

    def on_thin_line(self, xy_odom: np.ndarray, stamp_ns: int) -> bool:
        """
        A candidate at ``xy_odom`` (2,) continues a line of remembered thin hits.

        The hits within ``line_min_arm_m`` + 1.5 m (its own footprint, 0.6 m, left out) must
        lie within ``line_max_offset_m`` rms of a line through it and reach at least
        ``line_min_arm_m`` beyond it.
        """
        cfg = self.cfg
        v = cfg.voxel_size_m
        n = self._nxy
        reach = cfg.line_min_arm_m + 1.5
        w = int(np.ceil(reach / v))
        cx = int(np.floor(xy_odom[0] / v)) + n // 2
        cy = int(np.floor(xy_odom[1] / v)) + n // 2
        x0, x1 = max(cx - w, 0), min(cx + w + 1, n)
        y0, y1 = max(cy - w, 0), min(cy + w + 1, n)
        if x0 >= x1 or y0 >= y1:
            return False
        block = self._thin_s.reshape(n, n)[x0:x1, y0:y1]
        ix, iy = np.nonzero(self._now_s(stamp_ns) - block <= cfg.line_memory_s)
        if ix.size < 3:
            return False
        d = np.stack([(ix + x0 - n // 2 + 0.5) * v - xy_odom[0],
                      (iy + y0 - n // 2 + 0.5) * v - xy_odom[1]], axis=1)
        r = np.hypot(d[:, 0], d[:, 1])
        d = d[(r > 0.6) & (r <= reach)]
        if d.shape[0] < 3:
            return False
        # The line through the candidate: principal axis of the hits about it.
        _, vec = np.linalg.eigh(d.T @ d)
        axis = vec[:, 1]
        along = d @ axis
        off = d @ np.array([-axis[1], axis[0]])
        # One side suffices: the points where a swinging scanner's laser cuts a rope cover
        # a stretch of it, and the candidates at the ends of that stretch have hits on
        # their inner side only.
        return bool(np.sqrt(np.mean(off * off)) <= cfg.line_max_offset_m
                    and np.abs(along).max() >= cfg.line_min_arm_m)

    def _now_s(self, stamp_ns: int) -> float:
        if self._t0_ns is None:
            self._t0_ns = stamp_ns
        return (stamp_ns - self._t0_ns) * 1e-9

    def static_mask(self, xyz_odom: np.ndarray, stamp_ns: int) -> np.ndarray:
        """Per point (N,) bool: its voxel is static at ``stamp_ns``."""
        return self.static_mask_at(self._index(xyz_odom), stamp_ns)

    def static_mask_at(self, vox: np.ndarray, stamp_ns: int) -> np.ndarray:
        """:meth:`static_mask` for the voxels of the points (see :meth:`locate`)."""
        now = self._now_s(stamp_ns)
        inside = vox >= 0
        out = np.zeros(vox.shape[0], dtype=bool)
        j = vox[inside]
        score = self._score[j] * np.exp(-(now - self._last_s[j]) / self.cfg.time_constant_s)
        out[inside] = score >= self.threshold_s
        return out

    def update(self, xyz_odom: np.ndarray, stamp_ns: int) -> None:
        """Add one revolution's occupied voxels (points (N, 3) in odom)."""
        self.update_at(self._index(xyz_odom), stamp_ns)

    def update_at(self, vox: np.ndarray, stamp_ns: int) -> None:
        """:meth:`update` for the voxels of the points (see :meth:`locate`)."""
        now = self._now_s(stamp_ns)
        dt = 0.1 if self._prev_ns is None else (stamp_ns - self._prev_ns) * 1e-9
        self._prev_ns = stamp_ns
        dt = float(np.clip(dt, 0.01, self.cfg.max_gap_s))
        # Duplicates write the same value: no np.unique needed.
        j = vox[vox >= 0]
        decay = np.exp(-(now - self._last_s[j]) / self.cfg.time_constant_s)
        self._score[j] = self._score[j] * decay + dt
        self._last_s[j] = now


def transform(xyz: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Points (N, 3) moved by a 4x4 pose (odom <- velodyne)."""
    return xyz @ pose[:3, :3].T.astype(xyz.dtype) + pose[:3, 3].astype(xyz.dtype)
