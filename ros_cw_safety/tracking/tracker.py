"""
Motion-compensated multi-object tracker of the papers' section 2.2 (pure numpy/scipy).

Detections (extraction candidates) arrive per revolution in the sensor frame together with the
sensor pose in ``odom``; the tracker works in ``odom`` so that a swinging backhoe does not move
the workers (the papers' Figure 4 problem). Per revolution::

    predict every track (constant velocity, white-noise acceleration)
    gate: squared Mahalanobis distance, a hard distance limit, the class speed limit (spikes)
    associate: Hungarian on d^2 + ln|S| (or the papers' nearest cluster, greedy)
    update matched tracks (Kalman), vote the class, low-pass height and size
    coast unmatched confirmed tracks (flagged occluded); a coasting prediction in no candidate's
    shadow and not below the lowest laser stops (the worker would be seen there); drop
    tentative tracks that cannot confirm, birth tentative tracks
    delete confirmed tracks unseen longer than the hold (kept for re-identification)
    status: moving / stopping from the smoothed speed with hysteresis, sitting from height

State is batched: ``x`` (N, 4) = [px, py, vx, vy] in odom (m, m/s), ``P`` (N, 4, 4).
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ros_cw_safety.contract import (
    CANDIDATE_DTYPE,
    CLASS_BUCKET,
    CLASS_NAMES,
    CLASS_STATIC,
    CLASS_VEHICLE,
    CLASS_WORKER,
    TRACK_KEYS,
    TRACK_STATUS_MOVING,
    TRACK_STATUS_SITTING,
    TRACK_STATUS_STOPPING,
)
from ros_cw_safety.errors import CwSafetyError
from ros_cw_safety.tracking.config import ASSOCIATION_HUNGARIAN, TrackerConfig
from scipy.optimize import linear_sum_assignment

_N_CLASSES = max(CLASS_NAMES) + 1
_INFEASIBLE = 1e9
# Slack on the class speed limit for centroid noise of both detections, m.
_SPEED_SLACK_M = 0.5
_CORNERS = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=bool)


_POP8 = np.array([bin(i).count('1') for i in range(256)], dtype=np.int64)


def popcount_table(a: np.ndarray) -> np.ndarray:
    """Set bits of each element of an int64 array, by a byte table (any numpy)."""
    a = np.asarray(a, dtype=np.int64)
    return _POP8[a.reshape(-1).view(np.uint8)].reshape(a.shape + (8,)).sum(axis=-1)


# np.bitwise_count is numpy >= 2; Debian's python3-numpy (a colcon build) is 1.26.
popcount = getattr(np, 'bitwise_count', popcount_table)


def _assign(cost: np.ndarray, feasible: np.ndarray, rows: np.ndarray,
            cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian assignment of track ``rows`` to detection ``cols``; feasible pairs only."""
    if not len(rows) or not len(cols):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    r, k = linear_sum_assignment(cost[np.ix_(rows, cols)])
    r, k = rows[r], cols[k]
    ok = feasible[r, k]
    return r[ok].astype(np.int64), k[ok].astype(np.int64)


class LateCandidatesError(CwSafetyError):
    """Candidates stamped at or before the last update (late or duplicated delivery)."""


@dataclass(frozen=True, slots=True)
class Track:
    """One reported track; positions and velocities in odom."""

    id: int
    object_class: str
    x: float
    y: float
    z: float
    vx: float
    vy: float
    size_x: float
    size_y: float
    size_z: float
    height_m: float
    status: str
    occluded: bool
    confirmed: bool
    age_s: float
    last_seen_ns: int
    pos_std_m: float
    stamp_ns: int
    trail: tuple[tuple[float, float], ...] = ()

    @property
    def speed_mps(self) -> float:
        """Horizontal speed, m/s."""
        return math.hypot(self.vx, self.vy)

    def values(self) -> dict[str, Any]:
        """The contract's TRACK_KEYS mapping of this track."""
        v = {
            'id': self.id, 'class': self.object_class,
            'x_m': self.x, 'y_m': self.y, 'z_m': self.z,
            'vx_mps': self.vx, 'vy_mps': self.vy,
            'size_x_m': self.size_x, 'size_y_m': self.size_y, 'size_z_m': self.size_z,
            'height_m': self.height_m, 'status': self.status, 'occluded': self.occluded,
            'confirmed': self.confirmed, 'age_s': self.age_s,
            'last_seen_ns': self.last_seen_ns, 'pos_std_m': self.pos_std_m,
        }
        assert tuple(v) == TRACK_KEYS
        return v


@dataclass
class TrackerCounters:
    """Bad-input and lifecycle counts, reported on /diagnostics."""

    updates: int = 0
    late_dropped: int = 0
    nan_dropped: int = 0
    resets_backwards: int = 0
    spikes_rejected: int = 0
    tracks_born: int = 0
    tracks_deleted: int = 0
    reidentified: int = 0
    reid_undone: int = 0
    coasts_stopped: int = 0  # coasting tracks stopped in view (out of every shadow)
    extra: dict[str, int] = field(default_factory=dict)


def scan_fraction(x: np.ndarray, y: np.ndarray, cut_azimuth_deg: float = 0.0) -> np.ndarray:
    """
    Fraction of the revolution (0..1) at which the rotor points at sensor-frame (x, y).

    The VLP-16 azimuth grows clockwise seen from above (decoder: ``y = -r sin(azimuth)``),
    so azimuth = atan2(-y, x); a revolution starts at the driver's cut azimuth.
    """
    az = np.arctan2(-np.asarray(y, float), np.asarray(x, float)) - math.radians(cut_azimuth_deg)
    return np.mod(az, 2 * math.pi) / (2 * math.pi)


def scan_time_poses(pose: np.ndarray, twist: np.ndarray, dt_s: np.ndarray) -> np.ndarray:
    """
    (K, 4, 4) poses ``dt_s`` after ``pose`` under the constant sensor-frame ``twist``.

    ``twist``: (6,) [vx, vy, vz, wx, wy, wz] in the sensor frame (nav_msgs/Odometry's child
    frame), the same screw KISS-ICP's constant-velocity model uses.
    """
    dt_s = np.asarray(dt_s, float).reshape(-1)
    tw = np.asarray(twist, float).reshape(6)
    w = tw[3:] * dt_s[:, None]
    th = np.linalg.norm(w, axis=1)
    # Rodrigues, vectorised (no scipy object per candidate).
    safe = np.where(th > 1e-12, th, 1.0)
    k = w / safe[:, None]
    kx = np.zeros((len(dt_s), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx[:, 1, 0], kx[:, 2, 0], kx[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(th)[:, None, None], (1.0 - np.cos(th))[:, None, None]
    rot = np.eye(3)[None] + s * kx + c * (kx @ kx)
    motion = np.zeros((len(dt_s), 4, 4))
    motion[:, :3, :3] = rot
    motion[:, :3, 3] = tw[None, :3] * dt_s[:, None]
    motion[:, 3, 3] = 1.0
    return np.asarray(pose, float)[None] @ motion


def fractional_twist(delta: np.ndarray, dt_s: float) -> np.ndarray:
    """(6,) sensor-frame twist [v, w] of the relative motion ``delta`` (4x4) over ``dt_s``."""
    d = np.asarray(delta, float)
    cos = np.clip((np.trace(d[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    th = math.acos(cos)
    axis = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
    w = axis * (0.5 if th < 1e-9 else th / (2.0 * math.sin(th)))
    return np.r_[d[:3, 3], w] / dt_s


def candidates_to_odom(candidates: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """
    Candidates (CANDIDATE_DTYPE, sensor frame) moved into odom by ``pose`` (odom<-sensor).

    ``pose``: one 4x4, or (K, 4, 4), one per candidate (each at its scan time). Centroid and
    ground height are transformed; the axis-aligned box becomes the axis-aligned box of its
    transformed corners. Returns a new array.
    """
    out = np.array(candidates, dtype=CANDIDATE_DTYPE, copy=True)
    if out.size == 0:
        return out
    pose = np.asarray(pose, float)
    lo = np.stack([candidates['min_x'], candidates['min_y'], candidates['min_z']], 1).astype(float)
    hi = np.stack([candidates['max_x'], candidates['max_y'], candidates['max_z']], 1).astype(float)
    c = np.stack([out['x'], out['y'], out['z']], axis=1).astype(float)
    g = np.stack([candidates['x'], candidates['y'], candidates['ground_z']], axis=1).astype(float)
    # Box corners -> (n, 8, 3); transformed AABB.
    corners = np.where(_CORNERS[None], hi[:, None, :], lo[:, None, :])
    if pose.ndim == 2:
        rot, t = pose[:3, :3], pose[:3, 3]
        c = c @ rot.T + t
        out['ground_z'] = g @ rot[2] + t[2]
        corners = corners @ rot.T + t
    else:  # one pose per candidate (scan-time compensation)
        rot, t = pose[:, :3, :3], pose[:, :3, 3]
        c = np.einsum('kij,kj->ki', rot, c) + t
        out['ground_z'] = np.einsum('kj,kj->k', rot[:, 2], g) + t[:, 2]
        corners = np.einsum('kij,kcj->kci', rot, corners) + t[:, None, :]
    out['x'], out['y'], out['z'] = c[:, 0], c[:, 1], c[:, 2]
    bmin, bmax = corners.min(axis=1), corners.max(axis=1)
    for k, axis in enumerate('xyz'):
        out[f'min_{axis}'] = bmin[:, k]
        out[f'max_{axis}'] = bmax[:, k]
    return out


class Tracker:
    """Tracks extraction candidates in odom; ``update`` once per revolution."""

    # Per-track state is held as arrays (one row per track) so that a revolution costs a
    # fixed number of numpy calls, not Python work per track: the tracker must stay well
    # under 1 ms per revolution with 20 tracks.
    _FLOAT = ('z', 'height', 'speed', 'standing')

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        c = self.config
        self._max_speed = np.full(_N_CLASSES, c.max_speed_other_mps)
        self._max_speed[CLASS_WORKER] = c.max_speed_worker_mps
        self._max_speed[CLASS_BUCKET] = c.max_speed_bucket_mps
        self._max_speed[CLASS_VEHICLE] = c.max_speed_vehicle_mps
        self._max_speed[CLASS_STATIC] = c.max_speed_static_mps
        self._r = c.measurement_std_m ** 2
        self._qs_ratio = (c.status_accel_std_mps2 / c.process_accel_std_mps2) ** 2
        self._win_mask = (1 << c.confirm_window) - 1
        self._recent_mask = (1 << c.worker_recent_window) - 1
        self._next_id = 1
        self.counters = TrackerCounters()
        self._clear()

    def _clear(self) -> None:
        self._x = np.zeros((0, 4))
        self._p = np.zeros((0, 4, 4))
        # The status filter: the same model with more process noise, whose speed follows a
        # worker's starts and stops without widening the tracking filter's gates.
        self._xs = np.zeros((0, 4))
        self._ps = np.zeros((0, 4, 4))
        self._s = self._empty_state(0)
        self._trails: list[deque] = []
        self._lost: list[dict] = []  # deleted confirmed worker tracks, for re-identification
        # Re-identifications on probation: track id -> (the lost record, the track's own id
        # and birth stamp), undone when the class vote leaves worker within the probation.
        self._provisional: dict[int, tuple[dict, int, int]] = {}
        self._last_ns: int | None = None

    def _empty_state(self, n: int) -> dict[str, np.ndarray]:
        return {
            'id': np.zeros(n, np.int64), 'born_ns': np.zeros(n, np.int64),
            'last_seen_ns': np.zeros(n, np.int64), 'last_xy': np.zeros((n, 2)),
            'window': np.zeros(n, np.int64),  # bit k: detected k revolutions ago
            'worker_bits': np.zeros(n, np.int64),  # bit k: labelled worker k revolutions ago
            'revs': np.zeros(n, np.int64),  # revolutions since birth
            'hits': np.zeros(n, np.int64), 'votes': np.zeros((n, _N_CLASSES)),
            'klass': np.zeros(n, np.int64), 'size': np.zeros((n, 3)),
            'z': np.zeros(n), 'top': np.zeros(n), 'height': np.zeros(n), 'speed': np.zeros(n),
            'standing': np.zeros(n), 'confirmed': np.zeros(n, bool),
            'occluded': np.zeros(n, bool), 'moving': np.zeros(n, bool),
            'sitting': np.zeros(n, bool),
            'behind_scenery': np.zeros(n, bool),  # coasting in a static/vehicle shadow
            'was_worker': np.zeros(n, bool),  # has been a confirmed worker (re-id done once)
            'reid_ns': np.zeros(n, np.int64),  # stamp of a re-identification on probation
            'reid_undone': np.zeros(n, np.int64),  # id given back in probation (0: none)
        }

    def reset(self) -> None:
        """Forget every track (ids keep counting up, so an id is never reused)."""
        self._clear()

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the last accepted update."""
        return self._last_ns

    @property
    def n_tracks(self) -> int:
        """Live tracks, tentative included."""
        return len(self._x)

    # --- the revolution step --------------------------------------------------------------
    def update(
        self, candidates: np.ndarray, stamp_ns: int, pose: np.ndarray | None = None,
        twist: np.ndarray | None = None,
    ) -> list[Track]:
        """
        Advance to ``stamp_ns`` with one revolution's candidates; return the reported tracks.

        ``candidates``: CANDIDATE_DTYPE array, in odom, or in the sensor frame when ``pose``
        (4x4 float, odom <- velodyne at the revolution stamp) is given. ``twist`` (6,) [vx, vy,
        vz, wx, wy, wz], sensor frame, m/s and rad/s (the odometry's): with
        ``compensate_scan_time`` each candidate is moved with the pose at its scan time, and
        matched detections are moved back to the stamp along their track's velocity. Rows with
        a non-finite position are dropped and counted. Raises LateCandidatesError for a stamp
        at or less than ``max_backwards_s`` before the last update; an older stamp is a replay
        restart and resets the tracker.
        """
        c = self.config
        stamp_ns = int(stamp_ns)
        if self._last_ns is not None and stamp_ns <= self._last_ns:
            back_s = (self._last_ns - stamp_ns) * 1e-9
            if back_s <= c.max_backwards_s:
                self.counters.late_dropped += 1
                raise LateCandidatesError(
                    f'candidates stamped {back_s:.3f} s before the last update')
            self.counters.resets_backwards += 1
            self.reset()
        dets = np.asarray(candidates)
        if dets.dtype != CANDIDATE_DTYPE:
            dets = dets.astype(CANDIDATE_DTYPE)
        # Only what the tracker uses is moved into odom (the hot path): centroid and box size.
        xyz = np.stack([dets['x'], dets['y'], dets['z']], axis=1).astype(float)
        size = np.stack([dets['max_x'] - dets['min_x'], dets['max_y'] - dets['min_y'],
                         dets['max_z'] - dets['min_z']], axis=1).astype(float)
        scan_dt = np.zeros(len(dets))
        # The sensor at the revolution stamp (odom <- velodyne): the origin of the shadows.
        stamp_pose = np.eye(4) if pose is None else np.asarray(pose, float)
        if pose is not None and len(dets):
            pose = np.asarray(pose, float)
            if c.compensate_scan_time:
                scan_dt = scan_fraction(xyz[:, 0], xyz[:, 1], c.cut_azimuth_deg) * c.revolution_s
                if twist is not None and np.isfinite(twist).all():
                    pose = scan_time_poses(pose, twist, scan_dt)
            if pose.ndim == 2:
                xyz = xyz @ pose[:3, :3].T + pose[:3, 3]
                size = size @ np.abs(pose[:3, :3]).T  # extents of the rotated box
            else:
                xyz = np.einsum('kij,kj->ki', pose[:, :3, :3], xyz) + pose[:, :3, 3]
                size = np.einsum('kij,kj->ki', np.abs(pose[:, :3, :3]), size)
        finite = np.isfinite(xyz).all(axis=1)
        if not finite.all():
            self.counters.nan_dropped += int((~finite).sum())
            dets, scan_dt, xyz, size = dets[finite], scan_dt[finite], xyz[finite], size[finite]
            if pose is not None and pose.ndim == 3:
                pose = pose[finite]
        self.counters.updates += 1

        dt = 0.0 if self._last_ns is None else (stamp_ns - self._last_ns) * 1e-9
        self._last_ns = stamp_ns
        self._predict(dt)

        z = xyz[:, :2]
        # The box top in odom (a level sensor's vertical offsets): what the lowest laser must
        # reach for the object to be seen at all.
        top = xyz[:, 2] + (dets['max_z'] - dets['z']).astype(float)
        det_class = dets['object_class'].astype(np.int64).clip(0, _N_CLASSES - 1)
        height = dets['height_m'].astype(float)
        ti, di = self._associate(z, stamp_ns, det_class)
        n = len(self._x)
        matched = np.zeros(n, dtype=bool)
        matched[ti] = True
        st = self._s
        st['window'] = ((st['window'] << 1) | matched) & self._win_mask
        st['worker_bits'] = (st['worker_bits'] << 1) & self._recent_mask
        st['revs'] += 1
        if len(ti):
            # A detection describes its scan time: back to the stamp along the track.
            zt = z[di] - self._x[ti, 2:] * scan_dt[di, None]
            self._x[ti], self._p[ti] = self._kalman_update(self._x[ti], self._p[ti], zt)
            if self.config.status_accel_std_mps2 > 0.0:
                self._xs[ti], self._ps[ti] = self._kalman_update(self._xs[ti], self._ps[ti], zt)
            self._observe(ti, xyz[di, 2], top[di], size[di], height[di], z[di], det_class[di],
                          stamp_ns, dt)
        if self._provisional:
            self._probation(stamp_ns)
        self._miss(~matched)
        if self.config.coast_shadow_test and st['occluded'].any():
            self._shadow(dets, stamp_pose if pose is None else pose, stamp_pose)
        unmatched = np.ones(len(dets), dtype=bool)
        unmatched[di] = False
        if unmatched.any():
            self._birth(xyz[unmatched, 2], top[unmatched], size[unmatched], height[unmatched],
                        z[unmatched],
                        det_class[unmatched], stamp_ns)
        # After the association: a track at the end of its hold still takes this revolution's
        # detection (a worker hidden for exactly the hold keeps its track).
        self._expire(stamp_ns)
        self._status(dt)
        return self.tracks()

    def tracks(self) -> list[Track]:
        """The reported tracks at the last update (confirmed, plus tentative if configured)."""
        if self._last_ns is None or not len(self._x):
            return []
        st = self._s
        rows = np.flatnonzero(st['confirmed'] | self.config.report_tentative)
        if not len(rows):
            return []
        rows = rows.tolist()
        sitting, moving = st['sitting'][rows].tolist(), st['moving'][rows].tolist()
        x = self._x[rows].tolist()
        std = np.sqrt(np.maximum(0.5 * (self._p[rows, 0, 0] + self._p[rows, 1, 1]),
                                 0.0)).tolist()
        cols = [st[k][rows].tolist() for k in ('id', 'klass', 'z', 'height', 'occluded',
                                               'confirmed', 'born_ns', 'last_seen_ns')]
        size = st['size'][rows].tolist()
        trails = self._trails
        last = self._last_ns
        out = []
        for k, (tid, kl, zz, h, occ, conf, born, seen) in enumerate(zip(*cols, strict=True)):
            xk, sk = x[k], size[k]
            status = (TRACK_STATUS_SITTING if sitting[k] else
                      TRACK_STATUS_MOVING if moving[k] else TRACK_STATUS_STOPPING)
            out.append(Track(tid, CLASS_NAMES[kl], xk[0], xk[1], zz, xk[2], xk[3], sk[0], sk[1],
                             sk[2], h, status, occ, conf, (last - born) * 1e-9, seen, std[k],
                             last, tuple(trails[rows[k]])))
        return out

    # --- steps ----------------------------------------------------------------------------
    def _predict(self, dt: float) -> None:
        if not len(self._x) or dt <= 0.0:
            return
        f, qm = self._transition(dt)
        self._x = self._x @ f.T
        self._p = f @ self._p @ f.T + qm
        status = self.config.status_accel_std_mps2 > 0.0
        if status:
            self._xs = self._xs @ f.T
            self._ps = f @ self._ps @ f.T + qm * self._qs_ratio
        occluded = self._s['occluded']
        if occluded.any():
            # Behind scenery a worker walks on; hidden among people he stops and turns with
            # them (the shadow test stops a prediction that leaves every shadow).
            d = np.where(self._s['behind_scenery'], self.config.coast_scenery_decay_per_s,
                         self.config.coast_velocity_decay_per_s)[occluded]
            keep = ((1.0 - d) ** dt)[:, None]
            self._x[occluded, 2:] *= keep
            if status:
                self._xs[occluded, 2:] *= keep

    def _shadow(self, dets: np.ndarray, pose: np.ndarray, stamp_pose: np.ndarray) -> None:
        # A worker out of sight stands in the shadow of something the sensor sees nearer (a
        # truck, the machine, another person), or where no laser reaches (below the lowest
        # laser, close to a scanner high on a machine). A coasting prediction in neither stands
        # where he would have been seen: he stopped or turned out of sight (fixed_site: w2
        # crouching in the pit, where the constant velocity drifted 1 m across the pit in 3 s).
        # The track stops there; within the grace, the extraction's own short misses of a
        # worker in plain view keep his walk.
        c = self.config
        st = self._s
        occ = np.flatnonzero(st['occluded'])
        # Each track in the sensor frame at the stamp: its top against the lowest laser.
        top = np.empty((len(occ), 3))
        top[:, :2] = self._x[occ, :2]
        top[:, 2] = st['top'][occ]
        top = (top - stamp_pose[:3, 3]) @ stamp_pose[:3, :3]
        rng = np.hypot(top[:, 0], top[:, 1])
        shadowed = top[:, 2] < rng * math.tan(math.radians(c.coast_blind_elevation_deg))
        st['behind_scenery'][occ] = False
        if len(dets) and not shadowed.all():
            # Each candidate's azimuth span (its box corners, sensor frame) and nearest range;
            # a candidate seen at another scan time is turned by the sensor's yaw since.
            xs = np.array([dets['min_x'], dets['max_x']], float)  # (2, m)
            ys = np.array([dets['min_y'], dets['max_y']], float)
            near = np.hypot(np.clip(0.0, xs[0], xs[1]), np.clip(0.0, ys[0], ys[1]))
            az = np.arctan2(top[:, 1], top[:, 0])[:, None, None]
            if pose.ndim == 3:
                # The sensor's yaw at each candidate's scan time, from the stamp's.
                az = az - (np.arctan2(pose[:, 1, 0], pose[:, 0, 0])
                           - math.atan2(stamp_pose[1, 0], stamp_pose[0, 0]))[None, None, :]
            off = np.arctan2(ys[:, None, :], xs[None, :, :]).reshape(1, 4, -1) - az
            off = np.mod(off + math.pi, 2 * math.pi) - math.pi  # (n, 4, m)
            lo, hi = off.min(axis=1), off.max(axis=1)  # (n, m)
            margin = np.arctan2(c.coast_shadow_margin_m, np.maximum(rng, 0.1))[:, None]
            hides = (lo <= margin) & (hi >= -margin) & (hi - lo < math.pi)
            hides &= near[None, :] < (rng - c.coast_shadow_depth_m)[:, None]
            shadowed |= hides.any(axis=1)
            scenery = ((dets['object_class'] == CLASS_STATIC)
                       | (dets['object_class'] == CLASS_VEHICLE))
            st['behind_scenery'][occ] = (hides & scenery[None, :]).any(axis=1)
        unseen_s = (self._last_ns - st['last_seen_ns'][occ]) * 1e-9
        stop = occ[~shadowed & (unseen_s > c.coast_open_grace_s + 1e-6)]
        if len(stop):
            self.counters.coasts_stopped += int(
                np.count_nonzero(self._x[stop, 2:].any(axis=1)))
            self._x[stop, 2:] = 0.0
            self._xs[stop, 2:] = 0.0

    @functools.lru_cache(maxsize=8)  # noqa: B019 - a few distinct dt per tracker
    def _transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q = self.config.process_accel_std_mps2 ** 2
        qm = np.zeros((4, 4))
        qm[0, 0] = qm[1, 1] = dt ** 4 / 4 * q
        qm[0, 2] = qm[2, 0] = qm[1, 3] = qm[3, 1] = dt ** 3 / 2 * q
        qm[2, 2] = qm[3, 3] = dt ** 2 * q
        return f, qm

    def _expire(self, stamp_ns: int) -> None:
        c = self.config
        if self._lost:
            window_ns = round(c.reid_window_s * 1e9)
            self._lost = [m for m in self._lost if stamp_ns - m['last_seen_ns'] <= window_ns]
        if not len(self._x):
            return
        st = self._s
        var = 0.5 * (self._p[:, 0, 0] + self._p[:, 1, 1])
        hold_ns = round(c.occlusion_hold_s * 1e9)
        gone = st['confirmed'] & ((stamp_ns - st['last_seen_ns'] > hold_ns)
                                  | (var > c.max_coast_std_m ** 2))
        if not gone.any():
            return
        if c.reid_window_s > 0.0:
            for i in np.flatnonzero(gone & (st['klass'] == CLASS_WORKER)).tolist():
                self._lost.append({'id': int(st['id'][i]), 'born_ns': int(st['born_ns'][i]),
                                   'last_seen_ns': int(st['last_seen_ns'][i]),
                                   'last_xy': st['last_xy'][i].copy(),
                                   'standing': float(st['standing'][i])})
        self._remove(~gone)

    def _remove(self, keep: np.ndarray) -> None:
        if keep.all():
            return
        self.counters.tracks_deleted += int((~keep).sum())
        if self._provisional:
            for tid in self._s['id'][~keep].tolist():
                self._provisional.pop(tid, None)
        self._x, self._p = self._x[keep], self._p[keep]
        self._xs, self._ps = self._xs[keep], self._ps[keep]
        self._s = {k: v[keep] for k, v in self._s.items()}
        self._trails = [t for t, k in zip(self._trails, keep.tolist(), strict=True) if k]

    def _reidentify(self, i: int, stamp_ns: int) -> None:
        # The lost worker track that the worker could most easily have walked from: the least
        # fraction of the walking bound (workers only: statics and the bucket are re-found
        # where they were anyway). Nearest first gave w3's id (lost 5 s before, 4.6 m away)
        # to w4 (lost 9 s before, 5.3 m away) on fixed_site. The id this track held before
        # its probation undid it comes first.
        c = self.config
        st = self._s
        best, best_key = None, math.inf
        for k, lost in enumerate(self._lost):
            gap_s = (stamp_ns - lost['last_seen_ns']) * 1e-9
            d = float(np.hypot(*(st['last_xy'][i] - lost['last_xy'])))
            bound = c.reid_speed_mps * gap_s + c.reid_slack_m
            if d > min(bound, c.reid_max_m):
                continue
            key = -1.0 if lost['id'] == st['reid_undone'][i] else d / bound
            if key < best_key:
                best, best_key = k, key
        if best is None:
            return
        lost = self._lost.pop(best)
        if c.reid_probation_s > 0.0:
            self._provisional[lost['id']] = (lost, int(st['id'][i]), int(st['born_ns'][i]))
            st['reid_ns'][i] = stamp_ns
        st['id'][i], st['born_ns'][i] = lost['id'], lost['born_ns']
        st['standing'][i] = max(st['standing'][i], lost['standing'])
        self.counters.reidentified += 1

    def _probation(self, stamp_ns: int) -> None:
        # A re-identified track that stops being a worker within the probation was not that
        # worker: it takes its own id back and the lost worker's id waits again.
        st = self._s
        probation_ns = round(self.config.reid_probation_s * 1e9)
        for i in np.flatnonzero(st['reid_ns'] > 0).tolist():
            tid = int(st['id'][i])
            if st['klass'][i] != CLASS_WORKER:
                lost, own_id, own_born = self._provisional.pop(tid)
                st['id'][i], st['born_ns'][i] = own_id, own_born
                st['reid_undone'][i] = lost['id']
                self._lost.append(lost)
                # A worker who crouched (voted other) may be re-identified once he is a
                # worker again.
                st['was_worker'][i] = False
                self.counters.reid_undone += 1
            elif stamp_ns - st['reid_ns'][i] > probation_ns:
                self._provisional.pop(tid, None)
            else:
                continue
            st['reid_ns'][i] = 0

    def _associate(self, z: np.ndarray, stamp_ns: int,
                   det_class: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, m = len(self._x), len(z)
        none = np.zeros(0, np.int64)
        if n == 0 or m == 0:
            return none, none
        c = self.config
        st = self._s
        d = z[None, :, :] - self._x[:, None, :2]  # (n, m, 2)
        dx, dy = d[..., 0], d[..., 1]
        dist2 = dx * dx + dy * dy
        # Spike rejection by the class speed limit: the detection must be reachable from the
        # track's last detection in the time since (plus centroid noise).
        unseen = (stamp_ns - st['last_seen_ns']) * 1e-9
        reach = self._max_speed[st['klass']] * unseen + _SPEED_SLACK_M
        j = z[None, :, :] - st['last_xy'][:, None, :]
        reachable = (j[..., 0] ** 2 + j[..., 1] ** 2) <= (reach * reach)[:, None]
        # A coasting worker track does not jump onto what the extraction says is background
        # or a vehicle: it would carry the worker's class vote onto a truck's corner, which
        # stayed a worker for 8 s in the motion area (fixed_site: a false DANGER). Close to
        # its prediction it still may (a worker reappearing against a truck's side).
        coasting = st['occluded'] & (st['klass'] == CLASS_WORKER)
        if coasting.any():
            scenery = (det_class == CLASS_STATIC) | (det_class == CLASS_VEHICLE)
            reachable &= ~(coasting[:, None] & scenery[None, :]
                           & (dist2 > c.coast_scenery_gate_m ** 2))
        if c.association == ASSOCIATION_HUNGARIAN:
            s00 = self._p[:, 0, 0] + self._r
            s11 = self._p[:, 1, 1] + self._r
            s01 = self._p[:, 0, 1]
            det = s00 * s11 - s01 * s01
            d2 = (dx * dx * s11[:, None] - 2.0 * dx * dy * s01[:, None]
                  + dy * dy * s00[:, None]) / det[:, None]
            near = dist2 <= c.max_gate_m ** 2
            feasible = (d2 <= c.gate_chi2) & near & reachable
            self._count_spikes(near, feasible)
            if not feasible.any():
                return none, none
            cost = np.where(feasible, d2 + np.log(det)[:, None], _INFEASIBLE)
            if not c.confirmed_first:
                return _assign(cost, feasible, np.arange(n), np.arange(m))
            # Confirmed tracks choose first, tentative ones take the rest: a tentative track
            # (often a fragment of a split worker) must not win a worker's detection from its
            # confirmed track, which would then coast beside it as a duplicate.
            conf = st['confirmed']
            ti, di = _assign(cost, feasible, np.flatnonzero(conf), np.arange(m))
            left = np.setdiff1d(np.arange(m), di, assume_unique=True)
            tt, dt = _assign(cost, feasible, np.flatnonzero(~conf), left)
            return np.concatenate([ti, tt]), np.concatenate([di, dt])
        # The papers' nearest cluster: greedy by Euclidean distance inside a fixed gate.
        in_gate = dist2 <= c.nearest_gate_m ** 2
        feasible = in_gate & reachable
        self._count_spikes(in_gate, feasible)
        order = np.argsort(np.where(feasible, dist2, np.inf), axis=None)
        used_t, used_d, pairs = set(), set(), []
        for flat in order.tolist():
            r, k = divmod(flat, m)
            if not feasible[r, k]:
                break
            if r in used_t or k in used_d:
                continue
            used_t.add(r)
            used_d.add(k)
            pairs.append((r, k))
        if not pairs:
            return none, none
        arr = np.array(pairs, dtype=np.int64)
        return arr[:, 0], arr[:, 1]

    def _count_spikes(self, near: np.ndarray, feasible: np.ndarray) -> None:
        # A spike: a detection close to a confirmed track that no track's gate accepts.
        spikes = (near & self._s['confirmed'][:, None]).any(axis=0) & ~feasible.any(axis=0)
        self.counters.spikes_rejected += int(spikes.sum())

    def _kalman_update(self, x: np.ndarray, p: np.ndarray,
                       z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # S = P[:2, :2] + R, inverted in closed form (2x2 per track).
        s00, s11, s01 = p[:, 0, 0] + self._r, p[:, 1, 1] + self._r, p[:, 0, 1]
        det = s00 * s11 - s01 * s01
        s_inv = np.empty((len(x), 2, 2))
        s_inv[:, 0, 0], s_inv[:, 1, 1] = s11 / det, s00 / det
        s_inv[:, 0, 1] = s_inv[:, 1, 0] = -s01 / det
        k = p[:, :, :2] @ s_inv  # (k, 4, 2)
        y = z - x[:, :2]
        # P - K H P (H = [I 0]), symmetrised: cheaper than the Joseph form and as stable for
        # this optimal gain with a 2x2 innovation.
        p_new = p - k @ p[:, :2, :]
        return x + np.einsum('kij,kj->ki', k, y), 0.5 * (p_new + p_new.transpose(0, 2, 1))

    def _alpha(self, dt: float, tau: float) -> float:
        return 1.0 if tau <= 0.0 or dt <= 0.0 else 1.0 - math.exp(-dt / tau)

    def _observe(self, ti: np.ndarray, zc: np.ndarray, top: np.ndarray, size: np.ndarray,
                 height: np.ndarray,
                 z: np.ndarray, klass: np.ndarray, stamp_ns: int, dt: float) -> None:
        c = self.config
        st = self._s
        st['last_seen_ns'][ti] = stamp_ns
        st['last_xy'][ti] = z
        st['hits'][ti] += 1
        st['occluded'][ti] = False
        st['votes'][ti, klass] += 1.0
        votes = st['votes'][ti]
        best = np.argmax(votes, axis=1)
        cur = st['klass'][ti]
        k = np.arange(len(ti))
        # Ties keep the current class so the label does not flicker.
        st['klass'][ti] = np.where(votes[k, best] > votes[k, cur], best, cur)
        # Labelled worker in most recent revolutions, a track is a worker whatever its history
        # says: a worker seen only in part for seconds (legs hidden, climbing out of the pit)
        # got a track voted other, and stayed other once seen whole (fixed_site: w4 standing
        # in the motion area, no DANGER for 3 s).
        st['worker_bits'][ti] |= klass == CLASS_WORKER
        if c.worker_recent_hits > 0:
            recent = popcount(st['worker_bits'][ti]) >= c.worker_recent_hits
            st['klass'][ti[recent]] = CLASS_WORKER
        a = self._alpha(dt, c.height_smoothing_s)
        st['size'][ti] += a * (size - st['size'][ti])
        st['z'][ti] += a * (zc - st['z'][ti])
        st['top'][ti] += a * (top - st['top'][ti])
        st['height'][ti] += a * (height - st['height'][ti])
        newly = ~st['confirmed'][ti] & (popcount(st['window'][ti]) >= c.confirm_hits)
        st['confirmed'][ti[newly]] = True
        # Re-identification once, when a confirmed track first is a worker: at confirmation,
        # or later when its vote turns to worker (a crouching worker is first labelled other).
        worker = ti[st['confirmed'][ti] & (st['klass'][ti] == CLASS_WORKER)]
        first = worker[~st['was_worker'][worker]]
        if len(first):
            st['was_worker'][first] = True
            for i in first.tolist():
                if not self._lost:
                    break
                self._reidentify(i, stamp_ns)

    def _miss(self, unmatched: np.ndarray) -> None:
        if not unmatched.any():
            return
        c = self.config
        st = self._s
        st['occluded'] |= unmatched & st['confirmed']
        # A tentative track that can no longer reach M of N detections is dropped.
        seen = np.minimum(st['revs'], c.confirm_window)
        misses = seen - popcount(st['window'])
        dead = unmatched & ~st['confirmed'] & (misses > c.confirm_window - c.confirm_hits)
        if dead.any():
            self._remove(~dead)

    def _birth(self, zc: np.ndarray, top: np.ndarray, size: np.ndarray, height: np.ndarray,
               z: np.ndarray,
               klass: np.ndarray, stamp_ns: int) -> None:
        c = self.config
        n = len(z)
        new = self._empty_state(n)
        new['id'] = np.arange(self._next_id, self._next_id + n, dtype=np.int64)
        self._next_id += n
        new['born_ns'][:] = stamp_ns
        new['last_seen_ns'][:] = stamp_ns
        new['last_xy'] = z.copy()
        new['window'][:] = 1
        new['worker_bits'][:] = klass == CLASS_WORKER
        new['revs'][:] = 1
        new['hits'][:] = 1
        new['votes'][np.arange(n), klass] = 1.0
        new['klass'] = klass.copy()
        new['size'] = size.copy()
        new['z'] = zc.copy()
        new['top'] = top.copy()
        new['height'] = height.copy()
        new['standing'][:] = c.standing_height_m
        new['confirmed'][:] = c.confirm_hits <= 1
        self.counters.tracks_born += n
        p0 = np.diag([self._r, self._r, c.initial_velocity_std_mps ** 2,
                      c.initial_velocity_std_mps ** 2])
        x0 = np.zeros((n, 4))
        x0[:, :2] = z
        self._x = np.vstack([self._x, x0])
        self._p = np.concatenate([self._p, np.broadcast_to(p0, (n, 4, 4))], axis=0)
        self._xs = np.vstack([self._xs, x0])
        self._ps = np.concatenate([self._ps, np.broadcast_to(p0, (n, 4, 4))], axis=0)
        self._s = {k: np.concatenate([v, new[k]]) for k, v in self._s.items()}
        self._trails += [deque(maxlen=max(c.trail_length, 1)) for _ in range(n)]

    def _status(self, dt: float) -> None:
        if not len(self._x):
            return
        c = self.config
        st = self._s
        a_speed = self._alpha(dt, c.speed_smoothing_s)
        v = self._xs if c.status_accel_std_mps2 > 0.0 else self._x
        speeds = np.hypot(v[:, 2], v[:, 3])
        st['speed'] = np.where(st['hits'] > 1, st['speed'] + a_speed * (speeds - st['speed']),
                               0.0)
        st['moving'] = np.where(st['moving'], st['speed'] >= c.stopping_speed_mps,
                                st['speed'] > c.moving_speed_mps)
        if c.trail_length > 0:
            for trail, xy in zip(self._trails, self._x[:, :2].tolist(), strict=True):
                trail.append((xy[0], xy[1]))
        worker = st['klass'] == CLASS_WORKER
        # The tallest smoothed height seen is the worker's standing height.
        seen = worker & ~st['occluded']
        st['standing'] = np.where(seen, np.maximum(st['standing'], st['height']),
                                  st['standing'])
        ref = st['standing']
        stand_up = np.minimum(c.standing_height_ratio * ref, c.standing_min_height_m)
        sit_down = np.minimum(c.sitting_height_ratio * ref, c.sitting_max_height_m)
        sitting = np.where(st['sitting'], st['height'] < stand_up, st['height'] < sit_down)
        st['sitting'] = worker & ~st['moving'] & sitting


__all__ = ['LateCandidatesError', 'Track', 'Tracker', 'TrackerCounters', 'candidates_to_odom',
           'scan_fraction', 'scan_time_poses']
