"""
Candidates from clusters, and their class by geometric constraints (papers' step 4).

- worker: height above the local ground, footprint, occupied volume, standing on the ground
  (lowest point near it, and no laser under it that would hit his legs sees past it: not a
  bucket or an arm hanging over the ground; nor reaching below the ground round it wider than
  a person: the bucket in the pit) and enough points for a person at that range;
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
from ros_cw_safety.extraction.range_image import LAYERS, RangeImage

_PERSON_WIDTH_M = 0.45
_PERSON_HEIGHT_M = 1.7
_ELEVATIONS_RAD = np.radians(np.arange(-15.0, 16.0, 2.0))
# Above this height only a person's head (and a raised arm) is left to see, no wider than this.
_HEAD_ONLY_BOTTOM_M = 1.6
_HEAD_MAX_SIDE_M = 0.45
# Above the shoulders a lone head is narrower than a person's body (the helmet, 0.22 m; the
# ring across its crown shorter still), but never as thin as a post.
_HEAD_BOTTOM_M = 1.45
_HEAD_MIN_WIDTH_M = 0.07
_HEAD_MIN_RING_WIDTH_M = 0.06
# The lowest top ring a crouching person may show far from a low scanner, and how far above
# the least worker height the next laser up must pass for it to count (fixed_site, 1.3 m: a
# crouching person 15 m away is hit at 0.48 m, the next laser passes at 1.03 m).
_LOW_TOP_M = 0.35
_LOW_TOP_MARGIN_M = 0.3
# A person's crown (with a helmet) is at most this high: the narrower rules for his head
# alone are not for the boom seen 2.0-2.1 m up just over the lowest laser (backhoe_swing,
# 2.7-2.9 m off, where only a person taller than 2 m shows at all).
_HEAD_MAX_TOP_M = 1.95
# Rope posts and barrier poles are lower than this (the simulator's: 1 m).
_TALLER_THAN_POSTS_M = 1.3
# A return this much nearer than a candidate, in its columns, hides that ring from it.
_OCCLUDER_MARGIN_M = 0.6
# The machine's own body round a scanner on it (the cab roof and deck under a roof mount,
# 0.8-1 m off). Only it counts as hiding a person's legs: not a piece of a truck seen past
# the arm (fixed_site: truck pieces 12-13 m away in gaps of the machine at 4-5 m), nor the
# truck's top seen over its near side (backhoe_swing: the truck 2 m off at the dump).
OWN_BODY_M = 1.5
# Rings looking down at least 3 degrees: no return there means something inside the sensor's
# minimum range (the machine itself) took the beam; level rings may simply see nothing.
_DOWNWARD = _ELEVATIONS_RAD <= np.radians(-3.0)
# What is left of a person above an occluder is at least a crouching one's shoulders (a cone
# seen over the deck is lower).
_OCCLUDED_MIN_HEIGHT_M = 0.8
# Lasers at these heights over the ground under a candidate would hit a person's legs or hips
# (above the ground threshold, below his shoulders: higher, one passing beside his neck under
# his chin sees past him), and the least clearance under its lowest point that counts.
_LEGS_LO_M = 0.25
_LEGS_HI_M = 1.2
_CLEARANCE_M = 0.2
_CLEAR_MARGIN_M = 0.45
# A candidate this far below the ground round it reaches into a pit; wider than this across
# the line of sight it is not one person (shoulders and arms, 0.6 m).
_BELOW_GROUND_M = 0.15
_WIDER_THAN_PERSON_M = 0.7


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
    rope tied to it is one wide ring over narrow ones; a person is wide on every ring) and
    ``ring_width_hi_m`` the upper median (of two rings the wider: a person's torso under his
    head), ``azimuth_lo_rad`` and ``azimuth_hi_rad`` the azimuths of its edges (for
    :func:`occluded_rows`).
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
    rel_lo = np.zeros(k)
    rel_hi = np.zeros(k)
    rel_lo[nonempty] = np.minimum.reduceat(rel, st)
    rel_hi[nonempty] = np.maximum.reduceat(rel, st)
    span = rel_hi - rel_lo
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
        sorted_ext = gext[o3]
        top_i = max(gext.size - 1, 0)
        ring_width = np.where(n_rings > 0, sorted_ext[np.minimum(first + (n_rings - 1) // 2,
                                                                 top_i)], 0.0)
        ring_width_hi = np.where(n_rings > 0, sorted_ext[np.minimum(first + n_rings // 2,
                                                                    top_i)], 0.0)
    else:
        n_rings = np.zeros(k, np.int64)
        ring_width = np.zeros(k)
        ring_width_hi = np.zeros(k)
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
    piece = np.zeros(k, dtype=bool)
    if cl.first_piece is not None:
        piece[cl.first_piece:] = True
    return out, sel, {'piece': piece[sel],
                      'bottom_m': bottom[sel], 'width_m': width[sel], 'rings': n_rings[sel],
                      'ring_width_m': ring_width[sel], 'ring_width_hi_m': ring_width_hi[sel],
                      'azimuth_lo_rad': cen_az[sel] + rel_lo[sel],
                      'azimuth_hi_rad': cen_az[sel] + rel_hi[sel]}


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


def occluded_rows(ri: RangeImage, cands: np.ndarray, extras: dict[str, np.ndarray],
                  which: np.ndarray, own_body_m: float = OWN_BODY_M,
                  margin_m: float = _OCCLUDER_MARGIN_M,
                  samples: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    What each ring sees in the candidates' columns: (hidden by the machine, in front, beyond).

    Each (K, 16) bool. For the candidates flagged in ``which`` (K,), ``samples`` columns across
    each one's azimuth span: a ring is *in front* where most of them hold a return
    ``margin_m`` nearer than the candidate, *beyond* where most hold one ``margin_m`` farther
    or none (it passes the candidate: what it hits lies behind it); it is *hidden by the
    machine* a scanner on it stands on where the nearer return is also within ``own_body_m``
    of the sensor (cab roof, deck), or, on a downward-looking ring, there is no return at all
    (the machine's body inside the sensor's minimum range). With ``own_body_m`` 0 (a fixed
    scanner) nothing is hidden by the machine. Also sets ``extras['clear_rows']`` (K, 16):
    *beyond* by more than a person's depth (0.45 m) rather than ``margin_m``, for the lasers
    under a candidate (:func:`classify`: the truck or the pit wall right behind a hanging
    bucket).
    """
    k = cands.size
    hidden = np.zeros((k, LAYERS), dtype=bool)
    front = np.zeros((k, LAYERS), dtype=bool)
    beyond = np.zeros((k, LAYERS), dtype=bool)
    idx = np.flatnonzero(which)
    if idx.size == 0:
        return hidden, front, beyond
    lo = extras['azimuth_lo_rad'][idx]
    hi = extras['azimuth_hi_rad'][idx]
    az = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, samples)[None, :]
    az = np.remainder(az + np.pi, 2 * np.pi) - np.pi
    w = ri.width
    # The range image's own binning (truncation towards zero, negative bins wrapped).
    col = (az * (w / (2.0 * np.pi))).astype(np.int64)
    col = np.clip(col + (col < 0) * w, 0, w - 1)
    pix = ri.index[:, col]  # (16, K', samples)
    have = pix >= 0
    r = ri.range_xy_m[np.maximum(pix, 0)]
    rc = cands['range_m'][idx][None, :, None]
    near = have & (r < rc - margin_m)
    half = samples // 2
    front[idx] = (np.count_nonzero(near, axis=2) > half).T
    far = ~have | (r > rc + margin_m)
    # Under a floating candidate (see classify): past it by more than a person's depth.
    clear = ~have | (r > rc + _CLEAR_MARGIN_M)
    if own_body_m > 0.0:
        own = (near & (r < own_body_m)) | (~have & _DOWNWARD[:, None, None])
        hidden[idx] = (np.count_nonzero(own, axis=2) > half).T
        far &= ~own
        clear &= ~own
    beyond[idx] = (np.count_nonzero(far, axis=2) > half).T
    past = np.zeros((k, LAYERS), dtype=bool)
    past[idx] = (np.count_nonzero(clear, axis=2) > half).T
    extras['clear_rows'] = past
    return hidden, front, beyond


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
    bottom = extras['bottom_m']
    # Each laser's height above the candidate's ground at its range, the lasers the machine
    # under the scanner hides from it and those anything nearer hides (extras['hidden_rows'],
    # extras['front_rows'], from occluded_rows; none given: nothing hidden).
    beam_z = hs[:, None] + rng[:, None] * np.tan(_ELEVATIONS_RAD)[None, :]
    hidden = extras.get('hidden_rows')
    if hidden is None:
        hidden = np.zeros(beam_z.shape, dtype=bool)
    in_front = extras.get('front_rows')
    if in_front is None:
        in_front = np.zeros(beam_z.shape, dtype=bool)
    beyond = extras.get('beyond_rows')
    if beyond is None:  # no range image: every laser under the candidate passes it
        beyond = ~hidden
    above = beam_z >= 0.0
    # Lasers passing between the ground and the candidate's lowest point that do not end on
    # it: under a person they would hit his legs or feet (those within the ground threshold
    # are labelled ground, at his range); a rope, a boom, an edge floats. What cuts them off
    # nearer may hide legs or nothing: only the machine under the scanner is taken to hide.
    under = above & (beam_z < (bottom - 0.1)[:, None])
    free_below = np.count_nonzero(under & (beyond | in_front) & ~hidden, axis=1)
    # Density against a person as tall as the candidate (a crouching one near the sensor
    # spans a third of the lasers a standing one does), on the lasers not hidden from it.
    tall = np.clip(h, cfg.worker_min_height_m, _PERSON_HEIGHT_M)
    seen_rings = np.count_nonzero(above & (beam_z <= tall[:, None]) & ~hidden, axis=1)
    cols = _PERSON_WIDTH_M / (np.maximum(rng, 0.5) * np.radians(azimuth_resolution_deg))
    dense = cands['n_points'] >= cfg.worker_min_density * cols * np.maximum(seen_rings, 1)
    # The top of what it belongs to: the laser over it is not cut off by something nearer (a
    # truck's top seen under a nearer part of it is no head).
    rows = np.arange(h.size)
    over = np.argmax(beam_z > (h + 0.05)[:, None], axis=1)
    has_over = beam_z[rows, over] > h + 0.05
    capped = in_front[rows, over] & has_over
    # Far from a low scanner the rings are half a metre apart: a crouching person's top ring
    # can pass at his hips. His top lies anywhere below the next laser up (when that one sees
    # past him), so the lowest worker is judged against that, for a candidate at least
    # _LOW_TOP_M high.
    next_z = np.where(has_over, beam_z[rows, over], h)
    low_top = ((h >= _LOW_TOP_M) & ~capped
               & (next_z >= cfg.worker_min_height_m + _LOW_TOP_MARGIN_M))
    # Seen through a gap: every laser that would hit a person's body (up to his shoulders;
    # above them his head is narrower than what shows of him) at its range and does not land
    # on the candidate is cut off by something nearer (or by the machine under the scanner).
    # What shows is any part of a person (one ring of him between the arm's pieces, his legs
    # under it); in the open the lasers above a rope or a low piece pass beyond it.
    person_rows = above & (beam_z <= _HEAD_BOTTOM_M)
    on_it = (beam_z >= (bottom - 0.1)[:, None]) & (beam_z <= (h + 0.1)[:, None])
    through_gap = (np.any(person_rows & on_it, axis=1)
                   & ~np.any(person_rows & ~on_it & ~(in_front | hidden), axis=1))
    high_enough = (h >= cfg.worker_min_height_m) | low_top | (through_gap & (h >= _LOW_TOP_M))
    # What shows of a person whose legs a nearer object hides (the machine's deck and cab
    # roof behind a scanner on it), or who is lower than the lowest laser passes over them
    # (crouching near a high mount): no laser under it sees past it.
    upper_part = (free_below == 0) & ((h >= _OCCLUDED_MIN_HEIGHT_M) | low_top)
    # Lowest point: near the ground, or near the lowest laser where that passes above it.
    bottom_ok = (bottom <= np.maximum(cfg.worker_max_bottom_m,
                                      lowest_beam_height(rng, hs) + 0.3)) | upper_part
    # Where the lowest laser passes over a person's shoulders (close to a high mount) only his
    # head shows, and a raised arm: a patch that size, not a beam's top seen along its length.
    head_only = bottom > _HEAD_ONLY_BOTTOM_M
    head_ok = ~head_only | (long_side <= _HEAD_MAX_SIDE_M)
    # On each ring: a rope post is one wide ring (the rope) over narrow ones; a person as tall
    # as a rope post is never, but a taller one's top ring crosses only his head, half his
    # width (of two rings, one is his head). Only for one seen whole: not capped, and nothing
    # nearer crosses him either (a truck's side seen past the arm is cut).
    crossed = np.any(in_front & (beam_z >= bottom[:, None]) & (beam_z <= h[:, None]), axis=1)
    person_top = (h >= _TALLER_THAN_POSTS_M) & (h <= _HEAD_MAX_TOP_M)
    ring_width = np.where(person_top & ~capped & ~crossed,
                          extras.get('ring_width_hi_m', extras['ring_width_m']),
                          extras['ring_width_m'])
    wide = ((extras['width_m'] >= cfg.worker_min_width_m)
            & (ring_width >= cfg.worker_min_ring_width_m))
    # Only a head shows above the shoulders, or where no laser passes under the candidate
    # (the lowest one just under a crouching person's crown, close to the sensor).
    crown = (bottom > _HEAD_BOTTOM_M) | (
        (np.count_nonzero(under, axis=1) == 0) & (bottom >= _OCCLUDED_MIN_HEIGHT_M - 0.1))
    head = (crown & (long_side <= _HEAD_MAX_SIDE_M) & (h <= _HEAD_MAX_TOP_M) & ~capped
            & (extras['width_m'] >= _HEAD_MIN_WIDTH_M)
            & (extras['ring_width_m'] >= _HEAD_MIN_RING_WIDTH_M))
    # A person hit by several lasers shows on more than one of them (a lone ring segment at
    # head height in the open is a rope, a truck's edge or a roof line), unless the lasers
    # under the one that hits him are hidden or pass under the ground.
    rings_ok = ((extras['rings'] >= 2) | (expected_person_rings(rng, hs) < 4) | upper_part
                | through_gap)
    # A piece cut off a cluster against the background (clustering.split_people) stands on
    # the ground: no laser under it sees past it (the bucket over the truck it dumps into).
    piece = extras.get('piece')
    grounded = ~piece | (free_below == 0) if piece is not None else np.ones(h.size, bool)
    # Nothing stands under it: a laser passing below its lowest point, where it would hit a
    # person's legs, sees past it by more than his depth (or nothing): a bucket or an arm
    # hanging over the pit or the tracks, or in front of the truck it dumps into. What a
    # nearer object cuts off may hide legs and does not count. Only where the range image was
    # looked at (without one every laser under it would pass).
    floating = np.zeros(h.size, dtype=bool)
    if extras.get('beyond_rows') is not None:
        legs = (above & (beam_z >= _LEGS_LO_M) & (beam_z <= _LEGS_HI_M)
                & (beam_z < (bottom - _CLEARANCE_M)[:, None]))
        clear = extras.get('clear_rows', beyond)
        floating = np.any(legs & clear & ~hidden, axis=1)
    # Reaching below the ground round it and wider than a person: the bucket or the arm in the
    # pit (a person in a pit shows from his head down to the rim, no wider than himself).
    in_pit_wide = (bottom < -_BELOW_GROUND_M) & (extras['width_m'] >= _WIDER_THAN_PERSON_M)
    worker = (high_enough & grounded & (h <= cfg.worker_max_height_m)
              & (long_side <= cfg.worker_max_footprint_m) & (wide | head)
              & (cands['volume_m3'] <= cfg.worker_max_volume_m3)
              & bottom_ok & head_ok & rings_ok & dense & ~floating & ~in_pit_wide)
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
