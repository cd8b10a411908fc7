"""
Motion-compensated multi-object tracker of the papers' section 2.2 (pure numpy/scipy).

Detections (extraction candidates) arrive per revolution in the sensor frame together with the
sensor pose in ``odom``; the tracker works in ``odom`` so that a swinging backhoe does not move
the workers (the papers' Figure 4 problem). Per revolution::

    predict every track (constant velocity, white-noise acceleration)
    delete confirmed tracks occluded longer than the hold, tentative ones that cannot confirm
    gate: squared Mahalanobis distance, a hard distance limit, the class speed limit (spikes)
    associate: Hungarian on d^2 + ln|S| (or the papers' nearest cluster, greedy)
    update matched tracks (Kalman), vote the class, low-pass height and size
    coast unmatched confirmed tracks (flagged occluded), birth tentative tracks
    status: moving / stopping from the smoothed speed with hysteresis, sitting from height

State is batched: ``x`` (N, 4) = [px, py, vx, vy] in odom (m, m/s), ``P`` (N, 4, 4).
"""

from __future__ import annotations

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
    CLASS_UNKNOWN,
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
class _Meta:
    """Per-track bookkeeping besides the Kalman state."""

    id: int
    born_ns: int
    last_seen_ns: int
    last_xy: np.ndarray  # last associated detection, odom, m
    window: deque  # 1/0 per revolution since birth, last confirm_window
    votes: np.ndarray  # (classes,) detection count per class
    z: float
    height: float
    size: np.ndarray  # (3,) box size, m
    standing_ref: float
    trail: deque
    confirmed: bool = False
    occluded: bool = False
    speed: float = 0.0
    moving: bool = False
    sitting: bool = False
    klass: int = CLASS_UNKNOWN
    hits: int = 1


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
    extra: dict[str, int] = field(default_factory=dict)


def candidates_to_odom(candidates: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """
    Candidates (CANDIDATE_DTYPE, sensor frame) moved into odom by ``pose`` (4x4, odom<-sensor).

    Centroid and ground height are transformed; the axis-aligned box becomes the axis-aligned
    box of its transformed corners. Returns a new array.
    """
    out = np.array(candidates, dtype=CANDIDATE_DTYPE, copy=True)
    if out.size == 0:
        return out
    rot, t = np.asarray(pose[:3, :3], float), np.asarray(pose[:3, 3], float)
    c = np.stack([out['x'], out['y'], out['z']], axis=1).astype(float)
    c = c @ rot.T + t
    out['x'], out['y'], out['z'] = c[:, 0], c[:, 1], c[:, 2]
    g = np.stack([candidates['x'], candidates['y'], candidates['ground_z']], axis=1)
    out['ground_z'] = (g.astype(float) @ rot.T + t)[:, 2]
    lo = np.stack([candidates['min_x'], candidates['min_y'], candidates['min_z']], 1).astype(float)
    hi = np.stack([candidates['max_x'], candidates['max_y'], candidates['max_z']], 1).astype(float)
    # Box corners -> (n, 8, 3); transformed AABB.
    sel = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=bool)
    corners = np.where(sel[None], hi[:, None, :], lo[:, None, :]) @ rot.T + t
    bmin, bmax = corners.min(axis=1), corners.max(axis=1)
    for k, axis in enumerate('xyz'):
        out[f'min_{axis}'] = bmin[:, k]
        out[f'max_{axis}'] = bmax[:, k]
    return out


class Tracker:
    """Tracks extraction candidates in odom; ``update`` once per revolution."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        c = self.config
        self._max_speed = np.full(_N_CLASSES, c.max_speed_other_mps)
        self._max_speed[CLASS_WORKER] = c.max_speed_worker_mps
        self._max_speed[CLASS_BUCKET] = c.max_speed_bucket_mps
        self._max_speed[CLASS_VEHICLE] = c.max_speed_vehicle_mps
        self._max_speed[CLASS_STATIC] = c.max_speed_static_mps
        self._r = c.measurement_std_m ** 2
        self._next_id = 1
        self.counters = TrackerCounters()
        self._clear()

    def _clear(self) -> None:
        self._x = np.zeros((0, 4))
        self._p = np.zeros((0, 4, 4))
        self._meta: list[_Meta] = []
        self._last_ns: int | None = None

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
        return len(self._meta)

    # --- the revolution step --------------------------------------------------------------
    def update(
        self, candidates: np.ndarray, stamp_ns: int, pose: np.ndarray | None = None
    ) -> list[Track]:
        """
        Advance to ``stamp_ns`` with one revolution's candidates; return the reported tracks.

        ``candidates``: CANDIDATE_DTYPE array, in odom, or in the sensor frame when ``pose``
        (4x4 float, odom <- velodyne at the revolution stamp) is given. Rows with a non-finite
        position are dropped and counted. Raises LateCandidatesError for a stamp at or less
        than ``max_backwards_s`` before the last update; an older stamp is a replay restart
        and resets the tracker.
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
        if pose is not None:
            dets = candidates_to_odom(dets, np.asarray(pose, float))
        finite = np.isfinite(dets['x']) & np.isfinite(dets['y']) & np.isfinite(dets['z'])
        if not finite.all():
            self.counters.nan_dropped += int((~finite).sum())
            dets = dets[finite]
        self.counters.updates += 1

        dt = 0.0 if self._last_ns is None else (stamp_ns - self._last_ns) * 1e-9
        self._last_ns = stamp_ns
        self._predict(dt)
        self._expire(stamp_ns)

        z = np.stack([dets['x'], dets['y']], axis=1).astype(float)
        det_class = dets['object_class'].astype(int).clip(0, _N_CLASSES - 1)
        pairs = self._associate(z, stamp_ns)
        matched_tracks = np.zeros(len(self._meta), dtype=bool)
        matched_dets = np.zeros(len(dets), dtype=bool)
        if pairs:
            ti = np.array([p[0] for p in pairs])
            di = np.array([p[1] for p in pairs])
            matched_tracks[ti] = True
            matched_dets[di] = True
            self._kalman_update(ti, z[di])
            for i, j in zip(ti.tolist(), di.tolist(), strict=True):
                self._observe(self._meta[i], dets[j], z[j], det_class[j], stamp_ns, dt)
        self._miss(~matched_tracks)
        for j in np.flatnonzero(~matched_dets).tolist():
            self._birth(dets[j], z[j], det_class[j], stamp_ns)
        self._status(dt)
        return self.tracks()

    def tracks(self) -> list[Track]:
        """The reported tracks at the last update (confirmed, plus tentative if configured)."""
        if self._last_ns is None:
            return []
        out = []
        for i, m in enumerate(self._meta):
            if not (m.confirmed or self.config.report_tentative):
                continue
            x, p = self._x[i], self._p[i]
            if m.sitting:
                status = TRACK_STATUS_SITTING
            elif m.moving:
                status = TRACK_STATUS_MOVING
            else:
                status = TRACK_STATUS_STOPPING
            out.append(Track(
                id=m.id, object_class=CLASS_NAMES[m.klass],
                x=float(x[0]), y=float(x[1]), z=m.z, vx=float(x[2]), vy=float(x[3]),
                size_x=float(m.size[0]), size_y=float(m.size[1]), size_z=float(m.size[2]),
                height_m=m.height, status=status, occluded=m.occluded, confirmed=m.confirmed,
                age_s=(self._last_ns - m.born_ns) * 1e-9, last_seen_ns=m.last_seen_ns,
                pos_std_m=math.sqrt(max(0.5 * (p[0, 0] + p[1, 1]), 0.0)),
                stamp_ns=self._last_ns, trail=tuple(m.trail),
            ))
        return out

    # --- steps ----------------------------------------------------------------------------
    def _predict(self, dt: float) -> None:
        if not self._meta or dt <= 0.0:
            return
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q = self.config.process_accel_std_mps2 ** 2
        q2 = np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]]) * q
        qm = np.zeros((4, 4))
        qm[np.ix_([0, 2], [0, 2])] = q2
        qm[np.ix_([1, 3], [1, 3])] = q2
        self._x = self._x @ f.T
        self._p = f @ self._p @ f.T + qm
        occluded = np.array([m.occluded for m in self._meta])
        if occluded.any() and self.config.coast_velocity_decay_per_s > 0.0:
            keep = (1.0 - self.config.coast_velocity_decay_per_s) ** dt
            self._x[occluded, 2:] *= keep

    def _expire(self, stamp_ns: int) -> None:
        if not self._meta:
            return
        c = self.config
        var = 0.5 * (self._p[:, 0, 0] + self._p[:, 1, 1])
        hold_ns = round(c.occlusion_hold_s * 1e9)
        keep = np.ones(len(self._meta), dtype=bool)
        for i, m in enumerate(self._meta):
            unseen_ns = stamp_ns - m.last_seen_ns
            if m.confirmed and (unseen_ns > hold_ns or var[i] > c.max_coast_std_m ** 2):
                keep[i] = False
        self._remove(keep)

    def _remove(self, keep: np.ndarray) -> None:
        if keep.all():
            return
        self.counters.tracks_deleted += int((~keep).sum())
        self._x, self._p = self._x[keep], self._p[keep]
        self._meta = [m for m, k in zip(self._meta, keep, strict=True) if k]

    def _associate(self, z: np.ndarray, stamp_ns: int) -> list[tuple[int, int]]:
        n, m = len(self._meta), len(z)
        if n == 0 or m == 0:
            return []
        c = self.config
        pred = self._x[:, :2]
        d = z[None, :, :] - pred[:, None, :]  # (n, m, 2)
        dist = np.hypot(d[..., 0], d[..., 1])
        # Spike rejection by the class speed limit: the detection must be reachable from the
        # track's last detection in the time since (plus centroid noise).
        last_xy = np.array([t.last_xy for t in self._meta])
        unseen = np.array([(stamp_ns - t.last_seen_ns) * 1e-9 for t in self._meta])
        vmax = self._max_speed[[t.klass for t in self._meta]]
        jump = np.hypot(*(z[None, :, :] - last_xy[:, None, :]).transpose(2, 0, 1))
        reachable = jump <= (vmax * unseen + _SPEED_SLACK_M)[:, None]
        if c.association == ASSOCIATION_HUNGARIAN:
            s = self._p[:, :2, :2] + np.eye(2) * self._r
            det = s[:, 0, 0] * s[:, 1, 1] - s[:, 0, 1] * s[:, 1, 0]
            inv = np.stack([s[:, 1, 1], -s[:, 0, 1], -s[:, 1, 0], s[:, 0, 0]], 1) / det[:, None]
            d2 = (d[..., 0] ** 2 * inv[:, None, 0] + d[..., 0] * d[..., 1] * (inv[:, None, 1]
                  + inv[:, None, 2]) + d[..., 1] ** 2 * inv[:, None, 3])
            in_gate = (d2 <= c.gate_chi2) & (dist <= c.max_gate_m)
            feasible = in_gate & reachable
            self._count_spikes(dist <= c.max_gate_m, feasible)
            if not feasible.any():
                return []
            cost = np.where(feasible, d2 + np.log(det)[:, None], _INFEASIBLE)
            rows, cols = linear_sum_assignment(cost)
            pairs = zip(rows.tolist(), cols.tolist(), strict=True)
            return [(r, k) for r, k in pairs if feasible[r, k]]
        # The papers' nearest cluster: greedy by Euclidean distance inside a fixed gate.
        in_gate = dist <= c.nearest_gate_m
        feasible = in_gate & reachable
        self._count_spikes(in_gate, feasible)
        order = np.argsort(np.where(feasible, dist, np.inf), axis=None)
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
        return pairs

    def _count_spikes(self, near: np.ndarray, feasible: np.ndarray) -> None:
        # A spike: a detection close to a confirmed track that no track's gate accepts.
        confirmed = np.array([t.confirmed for t in self._meta])
        spikes = (near & confirmed[:, None]).any(axis=0) & ~feasible.any(axis=0)
        self.counters.spikes_rejected += int(spikes.sum())

    def _kalman_update(self, ti: np.ndarray, z: np.ndarray) -> None:
        x, p = self._x[ti], self._p[ti]
        s = p[:, :2, :2] + np.eye(2) * self._r
        k = p[:, :, :2] @ np.linalg.inv(s)  # (k, 4, 2)
        y = z - x[:, :2]
        self._x[ti] = x + np.einsum('kij,kj->ki', k, y)
        ikh = np.broadcast_to(np.eye(4), p.shape).copy()
        ikh[:, :, :2] -= k
        # Joseph form keeps P symmetric positive definite.
        p_new = ikh @ p @ ikh.transpose(0, 2, 1) + k @ (k.transpose(0, 2, 1) * self._r)
        self._p[ti] = p_new

    def _alpha(self, dt: float, tau: float) -> float:
        return 1.0 if tau <= 0.0 or dt <= 0.0 else 1.0 - math.exp(-dt / tau)

    def _observe(self, m: _Meta, det: np.void, z: np.ndarray, klass: int, stamp_ns: int,
                 dt: float) -> None:
        m.last_seen_ns = stamp_ns
        m.last_xy = z
        m.window.append(1)
        m.hits += 1
        m.occluded = False
        m.votes[klass] += 1.0
        best = int(np.argmax(m.votes))
        # Ties keep the current class so the label does not flicker.
        if m.votes[best] > m.votes[m.klass]:
            m.klass = best
        a = self._alpha(dt, self.config.height_smoothing_s)
        size = np.array([det['max_x'] - det['min_x'], det['max_y'] - det['min_y'],
                         det['max_z'] - det['min_z']], dtype=float)
        m.size += a * (size - m.size)
        m.z += a * (float(det['z']) - m.z)
        m.height += a * (float(det['height_m']) - m.height)
        if not m.confirmed and sum(m.window) >= self.config.confirm_hits:
            m.confirmed = True

    def _miss(self, unmatched: np.ndarray) -> None:
        if not unmatched.any():
            return
        c = self.config
        keep = np.ones(len(self._meta), dtype=bool)
        for i in np.flatnonzero(unmatched).tolist():
            m = self._meta[i]
            m.window.append(0)
            if m.confirmed:
                m.occluded = True
            elif len(m.window) - sum(m.window) > c.confirm_window - c.confirm_hits:
                keep[i] = False  # can no longer reach M of N
        self._remove(keep)

    def _birth(self, det: np.void, z: np.ndarray, klass: int, stamp_ns: int) -> None:
        c = self.config
        votes = np.zeros(_N_CLASSES)
        votes[klass] = 1.0
        size = np.array([det['max_x'] - det['min_x'], det['max_y'] - det['min_y'],
                         det['max_z'] - det['min_z']], dtype=float)
        m = _Meta(
            id=self._next_id, born_ns=stamp_ns, last_seen_ns=stamp_ns, last_xy=z,
            window=deque([1], maxlen=c.confirm_window), votes=votes, z=float(det['z']),
            height=float(det['height_m']), size=size, standing_ref=c.standing_height_m,
            trail=deque(maxlen=max(c.trail_length, 1)), klass=klass,
            confirmed=c.confirm_hits <= 1,
        )
        self._next_id += 1
        self.counters.tracks_born += 1
        p0 = np.diag([self._r, self._r, c.initial_velocity_std_mps ** 2,
                      c.initial_velocity_std_mps ** 2])
        self._x = np.vstack([self._x, [[z[0], z[1], 0.0, 0.0]]])
        self._p = np.concatenate([self._p, p0[None]], axis=0)
        self._meta.append(m)

    def _status(self, dt: float) -> None:
        c = self.config
        a_speed = self._alpha(dt, c.speed_smoothing_s)
        speeds = np.hypot(self._x[:, 2], self._x[:, 3])
        for i, m in enumerate(self._meta):
            m.speed += a_speed * (float(speeds[i]) - m.speed) if m.hits > 1 else 0.0
            if m.moving:
                m.moving = m.speed >= c.stopping_speed_mps
            else:
                m.moving = m.speed > c.moving_speed_mps
            if c.trail_length > 0:
                m.trail.append((float(self._x[i, 0]), float(self._x[i, 1])))
            if m.klass != CLASS_WORKER:
                m.sitting = False
                continue
            if not m.occluded:
                # The tallest smoothed height seen is the worker's standing height.
                m.standing_ref = max(m.standing_ref, m.height)
            if m.moving:
                m.sitting = False
            elif m.sitting:
                m.sitting = m.height < c.standing_height_ratio * m.standing_ref
            else:
                m.sitting = m.height < c.sitting_height_ratio * m.standing_ref


__all__ = ['LateCandidatesError', 'Track', 'Tracker', 'TrackerCounters', 'candidates_to_odom']
