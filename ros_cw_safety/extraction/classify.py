"""
Candidates from clusters, and their class by geometric constraints (papers' step 4).

- worker: height above the local ground, footprint, occupied volume, standing on the ground
  (lowest point near it) and enough points for a person at that range;
- vehicle: long and tall; everything else is ``other`` (``unknown`` beyond the range where
  the VLP-16's rings are too sparse to tell);
- bucket (scanner on the machine): the closest candidate inside the machine's reach in the
  sector the arm moves in. The scanner turns with the cab, so the arm's sector is fixed in
  the sensor frame; restricting the papers' "closest candidate" rule to it keeps a worker who
  stands beside the machine a worker.
"""

from __future__ import annotations

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety.extraction.clustering import Clusters
from ros_cw_safety.extraction.config import ClassifyConfig, MachineConfig

_PERSON_WIDTH_M = 0.45
_PERSON_HEIGHT_M = 1.7
_ELEVATIONS_RAD = np.radians(np.arange(-15.0, 16.0, 2.0))
# Above this height only a person's head (and a raised arm) is left to see, no wider than this.
_HEAD_ONLY_BOTTOM_M = 1.6
_HEAD_MAX_SIDE_M = 0.45


def candidates(xyz: np.ndarray, above_ground: np.ndarray, height: np.ndarray,
               cl: Clusters, keep: np.ndarray, ground_at_centroid: GroundLookup,
               voxel_size_m: float, ring: np.ndarray | None = None,
               column_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """
    Candidate table (K,) CANDIDATE_DTYPE of the clusters flagged in ``keep`` (n_clusters,).

    ``above_ground`` and ``height`` (N,) are per-point heights above the local ground and the
    major plane; ``ground_at_centroid(x, y)`` gives the local ground (major-plane height) and
    its sensor-frame z at positions. Ids are 0..K-1 by increasing range; class UNKNOWN.
    Returns (table, cluster of each row, extras: ``bottom_m`` lowest point above ground,
    ``width_m`` extent across the line of sight, ``rings`` rings that hit it, ``ring_width_m``
    median over those rings of each ring's extent across the line of sight (a post with a
    rope tied to it is one wide ring over narrow ones; a person is wide on every ring)).
    ``ring`` (N,) the points' rings; ``column_rad`` the azimuth of one range-image column
    (added to the spans: n points in a row cover n columns, not n - 1).
    """
    k = cl.n_clusters
    lab = cl.label
    pts = np.take(xyz, cl.point_index, axis=0).astype(np.float64)
    cnt = np.bincount(lab, minlength=k)
    safe = np.maximum(cnt, 1)
    rings_of = ring[cl.point_index].astype(np.int64) if ring is not None else \
        np.zeros(lab.shape[0], np.int64)
    # One sort by (cluster, ring) groups both the clusters and their rings.
    key = lab.astype(np.int64) * 16 + rings_of
    # Within a group the order does not matter; keys that fit 16 bits sort by radix (O(n)).
    order = np.argsort(key.astype(np.uint16) if k * 16 <= 1 << 16 else key, kind='stable')
    starts = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    nonempty = cnt > 0
    st = starts[nonempty]
    ps = np.take(pts, order, axis=0)
    mins = np.zeros((k, 3))
    maxs = np.zeros((k, 3))
    mins[nonempty] = np.minimum.reduceat(ps, st, axis=0)
    maxs[nonempty] = np.maximum.reduceat(ps, st, axis=0)
    ag = above_ground[cl.point_index][order].astype(np.float64)
    top = np.zeros(k)
    bottom = np.zeros(k)
    top[nonempty] = np.maximum.reduceat(ag, st)
    bottom[nonempty] = np.minimum.reduceat(ag, st)
    cen = np.stack([np.bincount(lab, pts[:, i], k) / safe for i in range(3)], axis=1)
    vox = np.bincount(cl.voxel_label, minlength=k)
    # Width across the line of sight: azimuth span (relative to the centroid) times range.
    az = np.arctan2(ps[:, 1], ps[:, 0])
    cen_az = np.arctan2(cen[:, 1], cen[:, 0])
    # Wrapped to [-pi, pi] by one correction either way (both angles lie in [-pi, pi]).
    rel = az - cen_az[lab[order]]
    rel -= (rel > np.pi) * (2 * np.pi)
    rel += (rel < -np.pi) * (2 * np.pi)
    span = np.zeros(k)
    span[nonempty] = np.maximum.reduceat(rel, st) - np.minimum.reduceat(rel, st)
    cen_r = np.hypot(cen[:, 0], cen[:, 1])
    width = (span + column_rad) * cen_r
    # Per (cluster, ring): extent across the line of sight; per cluster the median of those.
    ks = key[order]
    if ks.size:
        gst = np.concatenate([[0], np.flatnonzero(ks[1:] != ks[:-1]) + 1])
        gcl = ks[gst] // 16
        gext = (np.maximum.reduceat(rel, gst) - np.minimum.reduceat(rel, gst) + column_rad) \
            * cen_r[gcl]
        n_rings = np.bincount(gcl, minlength=k)
        o3 = np.lexsort((gext, gcl))
        first = np.concatenate([[0], np.cumsum(n_rings)[:-1]])
        ring_width = np.where(n_rings > 0,
                              gext[o3][np.minimum(first + (n_rings - 1) // 2,
                                                  max(gext.size - 1, 0))], 0.0)
    else:
        n_rings = np.zeros(k, np.int64)
        ring_width = np.zeros(k)
    sel = np.flatnonzero(keep & nonempty)
    rng = np.hypot(cen[sel, 0], cen[sel, 1])
    sel = sel[np.argsort(rng, kind='stable')]
    out = np.zeros(sel.size, dtype=contract.CANDIDATE_DTYPE)
    out['id'] = np.arange(sel.size)
    out['object_class'] = contract.CLASS_UNKNOWN
    out['moving'] = 1
    for i, name in enumerate('xyz'):
        out[name] = cen[sel, i]
        out[f'min_{name}'] = mins[sel, i]
        out[f'max_{name}'] = maxs[sel, i]
    out['height_m'] = top[sel]
    _, gz = ground_at_centroid(cen[sel, 0], cen[sel, 1])
    out['ground_z'] = gz
    out['range_m'] = np.hypot(cen[sel, 0], cen[sel, 1])
    out['volume_m3'] = vox[sel] * voxel_size_m ** 3
    out['n_points'] = cnt[sel]
    return out, sel, {'bottom_m': bottom[sel], 'width_m': width[sel], 'rings': n_rings[sel],
                      'ring_width_m': ring_width[sel]}


class GroundLookup:
    """Callable (x, y) -> (local ground height above the major plane, its sensor-frame z)."""

    def __init__(self, cell_ground_m: np.ndarray, grid: object, normal: np.ndarray,
                 d: float) -> None:
        self._g, self._grid, self._n, self._d = cell_ground_m, grid, normal, d

    def __call__(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Local ground height and its sensor-frame z at positions (x, y)."""
        g = self._g[self._grid.cell_of(np.asarray(x, np.float32), np.asarray(y, np.float32))]
        n = self._n
        # The point of height g above the plane, straight below (x, y) along the sensor z.
        z = (g - self._d - n[0] * x - n[1] * y) / n[2]
        return g, z


def expected_person_rings(range_m: np.ndarray, sensor_height_m: np.ndarray | float,
                          height_m: np.ndarray | float = _PERSON_HEIGHT_M) -> np.ndarray:
    """Lasers whose beam passes between the ground and a person's head at a range."""
    r = np.maximum(np.asarray(range_m, dtype=np.float64), 0.5)
    hs = np.broadcast_to(np.asarray(sensor_height_m, dtype=np.float64), r.shape)
    top = np.broadcast_to(np.asarray(height_m, dtype=np.float64), r.shape)
    z = hs[:, None] + r[:, None] * np.tan(_ELEVATIONS_RAD)[None, :]
    return np.count_nonzero((z >= 0.0) & (z <= top[:, None]), axis=1)


def expected_person_points(range_m: np.ndarray, azimuth_resolution_deg: float,
                           sensor_height_m: np.ndarray | float,
                           height_m: np.ndarray | float = _PERSON_HEIGHT_M) -> np.ndarray:
    """
    Points a person of ``height_m`` (standing by default) returns at a horizontal range.

    Counts the lasers whose beam passes between the ground and the person's head at that range,
    so the blind zone under the lowest laser near the sensor is not held against a candidate.
    """
    r = np.maximum(np.asarray(range_m, dtype=np.float64), 0.5)
    cols = _PERSON_WIDTH_M / (r * np.radians(azimuth_resolution_deg))
    return cols * np.maximum(expected_person_rings(r, sensor_height_m, height_m), 1)


def lowest_beam_height(range_m: np.ndarray, sensor_height_m: np.ndarray | float) -> np.ndarray:
    """Height above the ground of the lowest laser at a horizontal range (0 where it lands)."""
    r = np.asarray(range_m, dtype=np.float64)
    return np.maximum(sensor_height_m + r * np.tan(_ELEVATIONS_RAD[0]), 0.0)


def classify(cands: np.ndarray, extras: dict[str, np.ndarray], cfg: ClassifyConfig,
             machine: MachineConfig, azimuth_resolution_deg: float,
             sensor_height_m: float, front_rows: tuple[int, int] | None = None) -> None:
    """
    Set ``object_class`` of the candidate table in place (geometry, then the bucket rule).

    ``front_rows`` (bucket row, rest-of-front row; -1 where absent): the machine's front was
    split off (clustering.front_split), so its far end is the bucket and the rest of it the
    machine, instead of the closest-candidate rule.
    """
    if cands.size == 0:
        return
    sx = cands['max_x'] - cands['min_x']
    sy = cands['max_y'] - cands['min_y']
    long_side = np.maximum(sx, sy)
    h = cands['height_m']
    rng = cands['range_m']
    # The sensor's height over the candidate's own ground (a pit, a slope) sets what of a
    # person it can see: near the machine the lowest laser passes over the legs.
    hs = np.maximum(-cands['ground_z'].astype(np.float64), 0.1)
    # Density against a person as tall as the candidate (a crouching one near the sensor
    # spans a third of the lasers a standing one does).
    dense = cands['n_points'] >= cfg.worker_min_density * expected_person_points(
        rng, azimuth_resolution_deg, hs, np.clip(h, cfg.worker_min_height_m, _PERSON_HEIGHT_M))
    # Lowest point: near the ground, or near the lowest laser where that passes above it.
    bottom_ok = extras['bottom_m'] <= np.maximum(cfg.worker_max_bottom_m,
                                                 lowest_beam_height(rng, hs) + 0.3)
    # Where the lowest laser passes over a person's shoulders (close to a high mount) only his
    # head shows, and a raised arm: a patch that size, not a beam's top seen along its length.
    head_only = extras['bottom_m'] > _HEAD_ONLY_BOTTOM_M
    head_ok = ~head_only | (long_side <= _HEAD_MAX_SIDE_M)
    # A person hit by several lasers shows on more than one of them (a lone ring segment at
    # head height in the open is a rope, a truck's edge or a roof line).
    rings_ok = (extras['rings'] >= 2) | (expected_person_rings(rng, hs) < 4)
    worker = ((h >= cfg.worker_min_height_m) & (h <= cfg.worker_max_height_m)
              & (long_side <= cfg.worker_max_footprint_m)
              & (extras['width_m'] >= cfg.worker_min_width_m)
              & (extras['ring_width_m'] >= cfg.worker_min_ring_width_m)
              & (cands['volume_m3'] <= cfg.worker_max_volume_m3)
              & bottom_ok & head_ok & rings_ok & dense)
    vehicle = (long_side >= cfg.vehicle_min_length_m) & (h >= cfg.vehicle_min_height_m)
    cls = np.full(cands.size, contract.CLASS_OTHER, dtype=np.uint8)
    cls[vehicle] = contract.CLASS_VEHICLE
    cls[worker] = contract.CLASS_WORKER
    cls[(rng > cfg.max_classify_range_m) & ~worker] = contract.CLASS_UNKNOWN
    if front_rows is not None and front_rows[0] >= 0:
        for r in front_rows:
            if r >= 0:
                cls[r] = contract.CLASS_OTHER
        cls[front_rows[0]] = contract.CLASS_BUCKET
    elif machine.on_machine:
        az = np.degrees(np.arctan2(cands['y'], cands['x']))
        off = (az - machine.arm_azimuth_deg + 180.0) % 360.0 - 180.0
        # A person in the arm's sector is never taken for the bucket (the bucket below the
        # lowest laser, or behind the arm, leaves the person the closest candidate there).
        inside = ((np.abs(off) <= machine.arm_half_width_deg) & (rng >= machine.reach_min_m)
                  & (rng <= machine.reach_max_m) & ~worker)
        if np.any(inside):
            # Candidates are sorted by range: the first inside the reach is the closest.
            cls[np.flatnonzero(inside)[0]] = contract.CLASS_BUCKET
    cands['object_class'] = cls
