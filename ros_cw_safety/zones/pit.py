"""
The semi-underground zone (the drilling pit) from temporal point clouds (pure numpy/shapely).

Points are folded into a grid around the odom origin. The site's ground level is the median
height of the ground points (or a configured value); a cell in which at least ``min_points``
points of one cloud lie more than ``min_depth_m`` below that level has been seen deep. A cell
seen deep in ``min_hits`` clouds is pit; seeing it at site level again lowers its evidence, so a
filled pit disappears. Pit cells are closed morphologically (scan rings leave gaps) and each
connected patch of at least ``min_area_m2`` becomes one fence.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from ros_cw_safety.zones.config import PitConfig
from ros_cw_safety.zones.geometry import SOURCE_PIT, Zone
from scipy import ndimage
from shapely.geometry import Polygon

_MAX_HITS = 50


class PitDetector:
    """Accumulates clouds in odom and derives pit fences (semi_underground)."""

    def __init__(self, cfg: PitConfig) -> None:
        self.cfg = cfg
        self._n = int(math.ceil(2.0 * cfg.half_extent_m / cfg.cell_m))
        self._hits = np.zeros((self._n, self._n), dtype=np.int16)
        self._mask = np.zeros((self._n, self._n), dtype=bool)
        self._level: float | None = None
        self._zones: tuple[Zone, ...] = ()
        self.clouds = 0

    @property
    def site_level_m(self) -> float | None:
        """Site ground level in odom (None before the first cloud)."""
        return self._level

    @property
    def zones(self) -> tuple[Zone, ...]:
        """Current pit fences."""
        return self._zones

    def update(self, xyz_odom: np.ndarray, ground_mask: np.ndarray | None = None) -> bool:
        """
        Fold one cloud in; returns True when the pit fences changed.

        ``xyz_odom``: (N, 3) float, metres, odom frame. ``ground_mask``: (N,) bool of the
        extraction's ground label, or None (then the level is the median of per-cell minima).
        """
        cfg = self.cfg
        xyz = np.asarray(xyz_odom, dtype=np.float64)
        finite = np.isfinite(xyz).all(axis=1)
        xyz = xyz[finite]
        if ground_mask is not None:
            ground_mask = np.asarray(ground_mask, dtype=bool)[finite]
        ij = np.floor((xyz[:, :2] + cfg.half_extent_m) / cfg.cell_m).astype(np.int64)
        inside = ((ij >= 0) & (ij < self._n)).all(axis=1)
        xyz, ij = xyz[inside], ij[inside]
        if ground_mask is not None:
            ground_mask = ground_mask[inside]
        if xyz.shape[0] == 0:
            return False
        flat = ij[:, 0] * self._n + ij[:, 1]
        z = xyz[:, 2]
        level = self._estimate_level(z, flat, ground_mask)
        deep = (z < level - cfg.min_depth_m) & (z > level - cfg.max_below_m)
        near = np.abs(z - level) < 0.5 * cfg.min_depth_m
        size = self._n * self._n
        deep_count = np.bincount(flat[deep], minlength=size).reshape(self._n, self._n)
        near_count = np.bincount(flat[near], minlength=size).reshape(self._n, self._n)
        seen_deep = deep_count >= cfg.min_points
        seen_level = (near_count >= cfg.min_points) & (deep_count == 0)
        hits = self._hits.astype(np.int32)
        hits[seen_deep] += 1
        hits[seen_level] -= 1
        self._hits = np.clip(hits, 0, _MAX_HITS).astype(np.int16)
        self.clouds += 1
        mask = self._hits >= cfg.min_hits
        if mask.any():
            mask = ndimage.binary_closing(mask, structure=np.ones((3, 3), bool), iterations=1)
            mask |= self._hits >= cfg.min_hits
        if np.array_equal(mask, self._mask):
            return False
        self._mask = mask
        self._zones = self._polygons(mask)
        return True

    def _estimate_level(self, z: np.ndarray, flat: np.ndarray,
                        ground_mask: np.ndarray | None) -> float:
        cfg = self.cfg
        if math.isfinite(cfg.site_ground_z_m):
            self._level = cfg.site_ground_z_m
            return self._level
        if ground_mask is not None and ground_mask.sum() >= 10:
            estimate = float(np.median(z[ground_mask]))
        else:
            # Lowest point per cell, then the median cell: most of a site is at site level.
            order = np.lexsort((z, flat))
            first = np.ones(order.size, dtype=bool)
            first[1:] = flat[order][1:] != flat[order][:-1]
            estimate = float(np.median(z[order][first]))
        # A slow average: the level is a property of the site, not of one revolution.
        self._level = estimate if self._level is None else 0.9 * self._level + 0.1 * estimate
        return self._level

    def _polygons(self, mask: np.ndarray) -> tuple[Zone, ...]:
        cfg = self.cfg
        labels, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
        found = []
        for k in range(1, n + 1):
            ii, jj = np.nonzero(labels == k)
            if ii.size * cfg.cell_m ** 2 < cfg.min_area_m2:
                continue
            x0 = ii * cfg.cell_m - cfg.half_extent_m
            y0 = jj * cfg.cell_m - cfg.half_extent_m
            boxes = shapely.box(x0, y0, x0 + cfg.cell_m, y0 + cfg.cell_m)
            poly = shapely.union_all(boxes).buffer(0.0)
            if not isinstance(poly, Polygon):
                poly = poly.convex_hull
            # Drop holes: the inside of a pit's outline is pit even where it was not seen.
            found.append(Polygon(poly.exterior).simplify(cfg.cell_m * 0.25))
        found.sort(key=lambda p: (-p.area, p.centroid.x, p.centroid.y))
        return tuple(Zone(f'pit_{i + 1}', 'semi_underground', 'CAUTION', p, source=SOURCE_PIT)
                     for i, p in enumerate(found))
