"""
The extraction of one revolution, in the papers' four steps (section 2.1).

``Extractor(cfg).process(points, stamp_ns, sensor_pose=None)`` takes a POINT_DTYPE revolution
(sensor frame ``velodyne``) and returns labels and cluster ids per point, the candidate table
(contract.CANDIDATE_DTYPE) and per-stage timings:

1. range image (16 rows x azimuth bins, the 7D record);
2. ground: major plane (MSAC) + local ground, points above ground labelled;
3. voxel region growing of the above-ground points into candidates;
4. classification (bucket / worker / vehicle / other) and static versus moving against the
   background (fixed scanner) or the odometry-aligned static map (moving scanner).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety import points as P
from ros_cw_safety.extraction.background import StaticMap, transform
from ros_cw_safety.extraction.classify import (
    OWN_BODY_M,
    GroundLookup,
    candidates,
    classify,
    occluded_rows,
)
from ros_cw_safety.extraction.clustering import append_front, cluster, front_split, split_people
from ros_cw_safety.extraction.config import ExtractionConfig
from ros_cw_safety.extraction.ground import GroundEstimator, GroundResult
from ros_cw_safety.extraction.range_image import RangeImage, project

_CLASS_LABEL = np.full(256, P.LABEL_OBJECT, dtype=np.uint8)
_CLASS_LABEL[contract.CLASS_WORKER] = P.LABEL_WORKER
_CLASS_LABEL[contract.CLASS_BUCKET] = P.LABEL_BUCKET
_CLASS_LABEL[contract.CLASS_VEHICLE] = P.LABEL_VEHICLE
_CLASS_LABEL[contract.CLASS_STATIC] = P.LABEL_STATIC
# How far a worker's centroid moves when he crouches or kneels where he stood.
_CROUCH_SHIFT_M = 0.45
# A confident worker lying in learned background stays one when a confident worker's centroid
# was this near (a worker once merged with something and learned into the map).
_AGENT_NEAR_M = 0.6
# A weak worker at least this tall, on two rings or more each at least this wide, is shaped
# like a crouching person (the simulator's crouching body: 0.8-1.1 m, rings 0.13-0.23 m wide;
# posts and ropes 0.04-0.08 m; cones 0.7 m tall) and is never learned into the map.
_CROUCHED_MIN_M = 0.8
_BODY_RING_WIDTH_M = 0.12
STAGES = ('range_image', 'ground', 'clustering', 'classify', 'background', 'total')


@dataclass
class _Located:
    """The selected points of a revolution in the static map (rows: ``row`` of each point)."""

    row: np.ndarray  # (N,) int64 row of each revolution point, -1 when not selected
    points: np.ndarray  # (M, 3) odom
    voxel: np.ndarray  # (M,) int64, -1 outside the map
    column: np.ndarray  # (M,) int64 ground column, -1 outside the map


@dataclass
class ExtractionResult:
    """
    One revolution's extraction.

    ``label`` (N,) uint8 points.LABEL_*, ``cluster_id`` (N,) int32 (candidate id, -1 for none),
    ``candidates`` (K,) CANDIDATE_DTYPE (sensor frame, ids 0..K-1 by range), ``timings_ms``
    per stage (:data:`STAGES`), ``n_bad`` NaN/inf points, ``static_map_used`` False when the
    static-versus-moving test was skipped (no pose for a moving scanner, or mode off).
    """

    stamp_ns: int
    label: np.ndarray
    cluster_id: np.ndarray
    candidates: np.ndarray
    timings_ms: dict[str, float]
    n_bad: int
    static_map_used: bool
    ground: GroundResult = field(repr=False)
    range_image: RangeImage = field(repr=False)

    def labelled_points(self, points: np.ndarray) -> np.ndarray:
        """The revolution as contract.LABELLED_POINT_DTYPE (points plus label, cluster_id)."""
        out = np.zeros(points.shape[0], dtype=contract.LABELLED_POINT_DTYPE)
        for name in P.POINT_DTYPE.names:
            out[name] = points[name]
        out['label'] = self.label
        out['cluster_id'] = self.cluster_id
        return out


class Extractor:
    """Moving-object extraction for successive revolutions of one scanner."""

    def __init__(self, cfg: ExtractionConfig | None = None) -> None:
        self.cfg = cfg or ExtractionConfig()
        self.ground = GroundEstimator(self.cfg.ground)
        self.static_map = StaticMap(self.cfg.background) \
            if self.cfg.background.mode != 'off' else None
        self._scene = 0
        self._rings = np.zeros(0, np.int64)
        self._front_rows: tuple[int, int] | None = None
        self._where: _Located | None = None

    def reset(self) -> None:
        """Forget the previous plane and the static map."""
        self.ground.reset()
        if self.static_map is not None:
            self.static_map.reset()
        self._scene = 0

    def process(self, points: np.ndarray, stamp_ns: int,
                sensor_pose: np.ndarray | None = None) -> ExtractionResult:
        """
        Extract one revolution.

        ``points`` (N,) POINT_DTYPE in the sensor frame; ``stamp_ns`` the revolution's stamp;
        ``sensor_pose`` (4, 4) odom <- velodyne at that stamp, or None (fixed mode: identity;
        odometry mode: the static map is skipped for this revolution).
        """
        cfg = self.cfg
        t0 = time.perf_counter()
        # The coordinates as contiguous columns (cols.T: an (N, 3) view whose columns are
        # contiguous, for the per-point arithmetic of the range image and the ground, ~4x
        # faster than on the strided columns of an (N, 3) array) and as (N, 3) rows (for the
        # row gathers of clustering and classification).
        cols = np.empty((3, points.shape[0]), dtype=np.float32)
        cols[0], cols[1], cols[2] = points['x'], points['y'], points['z']
        xyz = np.empty((points.shape[0], 3), dtype=np.float32)
        xyz[:, 0], xyz[:, 1], xyz[:, 2] = cols
        ri = project(cols.T, points['intensity'], points['ring'],
                     azimuth_resolution_deg=cfg.range_image.azimuth_resolution_deg,
                     min_range_m=cfg.range_image.min_range_m,
                     max_range_m=cfg.range_image.max_range_m, scene=self._scene)
        self._scene += 1
        t1 = time.perf_counter()
        gr = self.ground.estimate(cols.T, ri)
        t2 = time.perf_counter()
        ccfg = cfg.clustering
        select = (ri.valid & ~gr.is_ground & ~gr.noise & (ri.range_xy_m <= ccfg.max_range_m)
                  & (gr.above_ground_m <= ccfg.max_height_m))
        mcfg = cfg.machine
        # The selected points in the static map, located once when first asked (every
        # question to the map this revolution is about some of them).
        self._where = None
        front = None
        if mcfg.on_machine and mcfg.front_half_width_m > 0.0:
            front, bucket = front_split(
                xyz, select, ri, ccfg, np.radians(mcfg.arm_azimuth_deg), mcfg.front_offset_m,
                mcfg.front_half_width_m, mcfg.reach_min_m, mcfg.reach_max_m,
                mcfg.bucket_size_m, self._static_points(xyz, select, stamp_ns, sensor_pose))
            if not front.any():
                front = None
        # (cols.T: the clustering gathers along contiguous coordinate columns.)
        cl = cluster(cols.T, select if front is None else select & ~front, ri, ccfg)
        if self._static_points_known(sensor_pose):
            cl = split_people(cols.T, cl, ri, gr.above_ground_m, ccfg.voxel_size_m,
                              lambda idx: self._static_of(xyz, idx, select, stamp_ns,
                                                          sensor_pose))
        if front is not None:
            cl, k_bucket = append_front(cl, xyz, front, bucket, ccfg.voxel_size_m)
        t3 = time.perf_counter()
        counts = np.bincount(cl.label, minlength=cl.n_clusters)
        keep = (counts >= ccfg.min_points) & (counts <= ccfg.max_points)
        lookup = GroundLookup(gr.cell_ground_m, self.ground.grid, gr.plane.normal, gr.plane.d)
        cands, sel, extras = candidates(xyz, gr.above_ground_m, gr.height_m, cl, keep, lookup,
                                        ccfg.voxel_size_m, points['ring'],
                                        np.radians(cfg.range_image.azimuth_resolution_deg))
        self._rings = extras['rings']
        self._ring_width = extras['ring_width_m']
        # What is in front of the candidates small enough to be a person (on a scanner on the
        # machine, what of it hides the legs of a person behind it).
        foot = np.maximum(cands['max_x'] - cands['min_x'], cands['max_y'] - cands['min_y'])
        maybe = ((foot <= cfg.classify.worker_max_footprint_m)
                 & (cands['height_m'] <= cfg.classify.worker_max_height_m))
        extras['hidden_rows'], extras['front_rows'], extras['beyond_rows'] = occluded_rows(
            ri, cands, extras, maybe, OWN_BODY_M if mcfg.on_machine else 0.0)
        front_rows = None
        if front is not None:
            rows = np.full(cl.n_clusters, -1, dtype=np.int64)
            rows[sel] = np.arange(sel.size)
            front_rows = (int(rows[k_bucket]), int(rows[k_bucket + 1]))
        self._front_rows = front_rows
        classify(cands, extras, cfg.classify, cfg.machine,
                 cfg.range_image.azimuth_resolution_deg, max(gr.plane.d, 0.0), front_rows)
        # Cluster label -> candidate id (-1: too small or too large).
        cand_of = np.full(cl.n_clusters, -1, dtype=np.int32)
        cand_of[sel] = cands['id'].astype(np.int32)
        t4 = time.perf_counter()
        static_used = self._static(xyz, select, cl, cand_of, cands, stamp_ns, sensor_pose,
                                   ri)
        t5 = time.perf_counter()
        label, cluster_id = self._labels(points.shape[0], ri, gr, select, cl, cand_of, cands)
        t6 = time.perf_counter()
        timings = {
            'range_image': (t1 - t0) * 1e3, 'ground': (t2 - t1) * 1e3,
            'clustering': (t3 - t2) * 1e3, 'classify': (t4 - t3 + t6 - t5) * 1e3,
            'background': (t5 - t4) * 1e3, 'total': (t6 - t0) * 1e3,
        }
        return ExtractionResult(stamp_ns=int(stamp_ns), label=label, cluster_id=cluster_id,
                                candidates=cands, timings_ms=timings, n_bad=ri.n_bad,
                                static_map_used=static_used, ground=gr, range_image=ri)

    def _static_points_known(self, sensor_pose: np.ndarray | None) -> bool:
        """The static map can be asked this revolution (a map, and a pose where needed)."""
        return self.static_map is not None and (sensor_pose is not None
                                                or self.cfg.background.mode == 'fixed')

    def _located(self, xyz: np.ndarray, select: np.ndarray,
                 sensor_pose: np.ndarray | None) -> _Located:
        """The selected points in odom, their voxels and columns (computed once a revolution)."""
        if self._where is None:
            idx = select.nonzero()[0]
            pts = xyz.take(idx, axis=0)
            if sensor_pose is not None:
                pts = transform(pts, np.asarray(sensor_pose, dtype=np.float64))
            row = np.full(select.shape[0], -1, dtype=np.int64)
            row[idx] = np.arange(idx.size)
            self._where = _Located(row, pts, *self.static_map.locate(pts))
        return self._where

    def _static_of(self, xyz: np.ndarray, idx: np.ndarray, select: np.ndarray, stamp_ns: int,
                   sensor_pose: np.ndarray | None) -> np.ndarray:
        """Points ``idx`` (selected ones) of the revolution in static voxels of the map."""
        where = self._located(xyz, select, sensor_pose)
        return self.static_map.static_mask_at(where.voxel[where.row[idx]], stamp_ns)

    def _static_points(self, xyz: np.ndarray, select: np.ndarray, stamp_ns: int,
                       sensor_pose: np.ndarray | None) -> np.ndarray | None:
        """Points (N,) of ``select`` in static voxels of the map (None: no map or pose)."""
        if not self._static_points_known(sensor_pose):
            return None
        where = self._located(xyz, select, sensor_pose)
        out = np.zeros(select.shape[0], dtype=bool)
        out[select.nonzero()[0]] = self.static_map.static_mask_at(where.voxel, stamp_ns)
        return out

    def _static(self, xyz: np.ndarray, select: np.ndarray, cl, cand_of: np.ndarray,
                cands: np.ndarray, stamp_ns: int, sensor_pose: np.ndarray | None,
                ri: RangeImage) -> bool:
        smap = self.static_map
        if smap is None or cands.size == 0 and cl.point_index.size == 0:
            return smap is not None and (sensor_pose is not None
                                         or self.cfg.background.mode == 'fixed')
        if sensor_pose is None and self.cfg.background.mode != 'fixed':
            return False
        # Rows of the located points (odom), by index arrays throughout: boolean row
        # selection is several times slower.
        where = self._located(xyz, select, sensor_pose)
        rows = where.row[cl.point_index]
        cid = cand_of[cl.label]
        hi = (cid >= 0).nonzero()[0]  # the clustered points in a candidate
        ci = cid[hi].astype(np.int64)
        rh = rows[hi]
        vox, col = where.voxel[rh], where.column[rh]
        k = cands.size
        n_of = np.bincount(ci, minlength=k)
        cls = cands['object_class']
        worker = cls == contract.CLASS_WORKER
        # Weak workers: low (a cone's height) or one ring (a rope); see background.py.
        weak = worker & ((cands['height_m'] < self.cfg.classify.confident_height_m)
                         | (self._rings < 2))
        confident = (worker & ~weak) | (cls == contract.CLASS_BUCKET)

        def of(flags: np.ndarray) -> np.ndarray:
            """Candidate points (of ``hi``) whose candidate is flagged."""
            return flags[ci].nonzero()[0]

        # The map is asked only where the answer matters: the bucket is never static, and
        # only weak workers are protected by the agent memory of the columns.
        strong = worker & ~weak
        bucket = cls == contract.CLASS_BUCKET
        if bucket.any():
            ask = of(~bucket)
            ci_ask = ci[ask]
            static_pt = smap.static_mask_at(vox[ask], stamp_ns)
        else:
            ci_ask = ci
            static_pt = smap.static_mask_at(vox, stamp_ns)
        # Counts of static points (integers: the same fractions as summing ones).
        frac = np.bincount(ci_ask[static_pt], minlength=k) / np.maximum(n_of, 1)
        mostly = frac >= self.cfg.background.static_fraction
        ask = of(weak)
        recent = np.bincount(ci[ask], smap.agent_recent_at(col[ask], stamp_ns), k) > 0
        # A confident worker lying mostly in learned background is static (a piece of the
        # parked truck or of the machine's tracks taken for a person; real workers reach ~20 %
        # static points), unless a confident worker's centroid was near it within
        # agent_memory_s: one who was merged with something and learned into the map stays a
        # worker. The centroids, not the columns: anything once taken for a worker (the bucket,
        # the truck's edge) marks the columns round it for minutes.
        background = strong & mostly
        for i in background.nonzero()[0]:
            c = where.points.take(rh[ci == i], axis=0).mean(axis=0)
            if smap.agent_near(c[:2], stamp_ns, _AGENT_NEAR_M):
                background[i] = False
        static = mostly & ((~worker & ~confident) | (weak & ~recent) | background)
        # One-ring weak workers continuing a line of remembered thin hits: a rope. They are
        # protected only by a confident worker's centroid close by (one who stood beside the
        # rope marked the columns over it; one who crouched has his centroid where he stood).
        one_ring = self._rings < 2
        thin = one_ring & ~confident
        for i in (weak & one_ring & ~static).nonzero()[0]:
            c = where.points.take(rh[ci == i], axis=0).mean(axis=0)
            if not smap.agent_near(c[:2], stamp_ns, _CROUCH_SHIFT_M) \
                    and smap.on_thin_line(c[:2], stamp_ns):
                static[i] = True
        cands['moving'] = np.where(static, 0, 1).astype(np.uint8)
        lift = static & ((cls == contract.CLASS_OTHER) | (cls == contract.CLASS_UNKNOWN)
                         | weak | background)
        # What is background is no agent: it neither enters the map as one nor marks it.
        confident &= ~background
        strong &= ~background
        cls[lift] = contract.CLASS_STATIC
        # Learn from everything but confident agents (they never enter the map) and weak
        # workers shaped like a crouching person (on two rings or more, a crouching person's
        # height, each ring as wide as a body, not a post's or a rope's few centimetres): one
        # who appeared crouching and never stood up is not made background by keeping still
        # (backhoe_swing: static after 14-20 s). Cones (0.7 m), posts and ropes are learned.
        crouched = weak & (self._rings >= 2) & (cands['height_m'] >= _CROUCHED_MIN_M) \
            & (self._ring_width >= _BODY_RING_WIDTH_M)
        learn = np.ones(rows.shape[0], dtype=bool)
        learn[hi[of(confident | crouched)]] = False
        smap.update_at(where.voxel[rows[learn.nonzero()[0]]], stamp_ns)
        # Small learned objects (cones, posts) keep their memory while a worker hides them.
        foot = np.maximum(cands['max_x'] - cands['min_x'], cands['max_y'] - cands['min_y'])
        small = (foot <= self.cfg.classify.worker_max_footprint_m) & ~confident
        if small.any():
            smap.track_small_at(vox[of(small)])
        if smap.tracks_small:
            z = xyz[:, 2]

            def range_at(r: np.ndarray, c: np.ndarray) -> np.ndarray:
                """Range of the returns at pixels (inf where none)."""
                p = ri.index[r, c]
                j = np.maximum(p, 0)
                rxy, zj = ri.range_xy_m[j], z[j]
                out = np.sqrt(rxy * rxy + zj * zj)
                out[p < 0] = np.inf
                return out

            smap.hold_occluded_at(range_at, ri.width, None if sensor_pose is None
                                  else np.asarray(sensor_pose, dtype=np.float64), stamp_ns)
        smap.mark_agents_at(col[of(strong)], stamp_ns)
        agents = strong.nonzero()[0]
        if agents.size:
            # Centroids of the agents alone (the same sums, in the same order, as over all).
            ia = of(strong)
            ra = rh[ia]
            sums = np.stack([np.bincount(ci[ia], where.points[ra, j], k) for j in (0, 1)],
                            axis=1)
            nn = np.maximum(n_of, 1)[:, None]
            smap.mark_agent_centres((sums / nn)[agents], stamp_ns)
        smap.mark_thin_at(col[of(thin)], stamp_ns)
        return True

    def _labels(self, n: int, ri: RangeImage, gr: GroundResult, select: np.ndarray, cl,
                cand_of: np.ndarray, cands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        label = np.full(n, P.LABEL_UNKNOWN, dtype=np.uint8)
        label[ri.valid & ~select] = P.LABEL_OBJECT  # above ground, beyond clustering limits
        label[gr.is_ground] = P.LABEL_GROUND
        label[gr.noise] = P.LABEL_NOISE
        if ri.n_bad:
            label[~ri.finite] = P.LABEL_NOISE
        cluster_id = np.full(n, -1, dtype=np.int32)
        cluster_id[cl.point_index] = cand_of[cl.label]
        # Label per cluster, then per point (one gather): candidates by class, the rest noise.
        cls = cands['object_class']
        of_cluster = np.full(cand_of.shape[0], P.LABEL_NOISE, dtype=np.uint8)
        have = (cand_of >= 0).nonzero()[0]
        of_cluster[have] = _CLASS_LABEL[cls[cand_of[have]]]
        label[cl.point_index] = of_cluster[cl.label]
        return label, cluster_id
