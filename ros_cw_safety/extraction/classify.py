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


def candidates(xyz: np.ndarray, above_ground: np.ndarray, height: np.ndarray,
               cl: Clusters, keep: np.ndarray, ground_at_centroid: 'GroundLookup',
               voxel_size_m: float) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """
    Candidate table (K,) CANDIDATE_DTYPE of the clusters flagged in ``keep`` (n_clusters,).

    ``above_ground`` and ``height`` (N,) are per-point heights above the local ground and the
    major plane; ``ground_at_centroid(x, y)`` gives the local ground (major-plane height) and
    its sensor-frame z at positions. Ids are 0..K-1 by increasing range; class UNKNOWN.
    Returns (table, cluster of each row, extras: ``bottom_m`` lowest point above ground,
    ``width_m`` extent across the line of sight).
    """
    k = cl.n_clusters
    lab = cl.label
    pts = xyz[cl.point_index].astype(np.float64)
    cnt = np.bincount(lab, minlength=k)
    safe = np.maximum(cnt, 1)
    order = np.argsort(lab, kind='stable')
    starts = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    nonempty = cnt > 0
    st = starts[nonempty]
    ps = pts[order]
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
    rel = (az - cen_az[lab[order]] + np.pi) % (2 * np.pi) - np.pi
    span = np.zeros(k)
    span[nonempty] = np.maximum.reduceat(rel, st) - np.minimum.reduceat(rel, st)
    width = span * np.hypot(cen[:, 0], cen[:, 1])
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
    return out, sel, {'bottom_m': bottom[sel], 'width_m': width[sel]}


class GroundLookup:
    """Callable (x, y) -> (local ground height above the major plane, its sensor-frame z)."""

    def __init__(self, cell_ground_m: np.ndarray, grid: object, normal: np.ndarray,
                 d: float) -> None:
        self._g, self._grid, self._n, self._d = cell_ground_m, grid, normal, d

    def __call__(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self._g[self._grid.cell_of(np.asarray(x, np.float32), np.asarray(y, np.float32))]
        n = self._n
        # The point of height g above the plane, straight below (x, y) along the sensor z.
        z = (g - self._d - n[0] * x - n[1] * y) / n[2]
        return g, z


def expected_person_points(range_m: np.ndarray, azimuth_resolution_deg: float,
                           sensor_height_m: float) -> np.ndarray:
    """
    Points a standing person returns at a horizontal range (one return per laser).

    Counts the lasers whose beam passes between the ground and the person's head at that range,
    so the blind zone under the lowest laser near the sensor is not held against a candidate.
    """
    r = np.maximum(np.asarray(range_m, dtype=np.float64), 0.5)
    cols = _PERSON_WIDTH_M / (r * np.radians(azimuth_resolution_deg))
    z = sensor_height_m + r[:, None] * np.tan(_ELEVATIONS_RAD)[None, :]
    rings = np.count_nonzero((z >= 0.0) & (z <= _PERSON_HEIGHT_M), axis=1)
    return cols * np.maximum(rings, 1)


def classify(cands: np.ndarray, extras: dict[str, np.ndarray], cfg: ClassifyConfig,
             machine: MachineConfig, azimuth_resolution_deg: float,
             sensor_height_m: float) -> None:
    """Set ``object_class`` of the candidate table in place (geometry, then the bucket rule)."""
    if cands.size == 0:
        return
    sx = cands['max_x'] - cands['min_x']
    sy = cands['max_y'] - cands['min_y']
    long_side = np.maximum(sx, sy)
    h = cands['height_m']
    rng = cands['range_m']
    dense = cands['n_points'] >= cfg.worker_min_density * expected_person_points(
        rng, azimuth_resolution_deg, sensor_height_m)
    worker = ((h >= cfg.worker_min_height_m) & (h <= cfg.worker_max_height_m)
              & (long_side <= cfg.worker_max_footprint_m)
              & (extras['width_m'] >= cfg.worker_min_width_m)
              & (cands['volume_m3'] <= cfg.worker_max_volume_m3)
              & (extras['bottom_m'] <= cfg.worker_max_bottom_m) & dense)
    vehicle = (long_side >= cfg.vehicle_min_length_m) & (h >= cfg.vehicle_min_height_m)
    cls = np.full(cands.size, contract.CLASS_OTHER, dtype=np.uint8)
    cls[vehicle] = contract.CLASS_VEHICLE
    cls[worker] = contract.CLASS_WORKER
    cls[(rng > cfg.max_classify_range_m) & ~worker] = contract.CLASS_UNKNOWN
    if machine.on_machine:
        az = np.degrees(np.arctan2(cands['y'], cands['x']))
        off = (az - machine.arm_azimuth_deg + 180.0) % 360.0 - 180.0
        inside = ((np.abs(off) <= machine.arm_half_width_deg) & (rng >= machine.reach_min_m)
                  & (rng <= machine.reach_max_m))
        if np.any(inside):
            # Candidates are sorted by range: the first inside the reach is the closest.
            cls[np.flatnonzero(inside)[0]] = contract.CLASS_BUCKET
    cands['object_class'] = cls
