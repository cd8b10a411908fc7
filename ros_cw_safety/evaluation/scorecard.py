"""
The scorecard: the graph's recorded outputs scored against the simulator's ground truth (pure).

Inputs are plain data, so the scorecard is tested without ROS and can be recomputed from the
files ``cw-safety eval`` leaves behind:

- :class:`Truth`: the simulator's JSON-lines ground truth (one record per revolution, in the
  site frame and the host clock, plus event records such as ``lidar_dropout``);
- :class:`Recording`: what the eval runner's recorder received, per topic, as
  :class:`Message` objects (header stamp, receive time, one dict per candidate row or
  DiagnosticStatus), the nodes that ran and their CPU time.

Frames: candidates are in ``velodyne`` (moved into the site frame with that revolution's
ground-truth sensor pose); tracks, identities and alerts are in ``odom``, the sensor's pose at
the first revolution, so the truth is moved into ``odom`` with the sensor pose at the first
revolution the graph processed. Time: truth and graph stamps share the host clock.

:func:`score` returns the nested report (``detection``, ``mot``, ``identity``, ``alerts``,
``activities``, ``perf``); a value is ``None`` only when the node that would produce it did not
run, or when the scenario has nothing to measure it on (no dropout: no fault latency).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from ros_cw_safety import contract as c
from scipy.optimize import linear_sum_assignment

# Topic keys of a Recording (the contract's names).
T_CANDIDATES = c.TOPIC_CANDIDATES
T_TRACKS = c.TOPIC_TRACKS
T_IDENTIFIED = c.TOPIC_IDENTIFIED
T_ALERTS = c.TOPIC_ALERTS
T_ACTIVITIES = c.TOPIC_ACTIVITIES
T_ODOM = c.TOPIC_ODOM
T_DIAGNOSTICS = '/diagnostics'

# Which node's presence makes a section measurable.
_NODE_OF = {
    'detection': 'extraction',
    'mot': 'tracker',
    'identity': 'identity_fusion',
    'alerts': 'geofence',
    'activities': 'geofence',
}

_NEVER = 1e9  # a cost no gated pair reaches


@dataclass(frozen=True)
class ScoreConfig:
    """Matching rules of the scorecard (the issue's: workers matched within 0.5 m)."""

    match_radius_m: float = 0.5  # detection and MOT gate, horizontal distance
    bucket_radius_m: float = 1.0  # a bucket candidate this close to the bucket found it
    identity_warmup_s: float = 15.0  # co-observation before identity.accuracy counts
    danger_merge_gap_s: float = 1.0  # entries/alerts closer than this are one event
    min_entry_s: float = 0.3  # a ground-truth entry shorter than this is a brush, not scored
    alert_before_s: float = 1.0  # a DANGER this long before the entry still counts for it
    alert_after_s: float = 1.0  # ... and this long after the exit
    alert_assoc_radius_m: float = 1.5  # an agent this close to the worker is that worker
    activity_tolerance_s: float = 2.0  # an activity event this close in time matches
    occluded_gt: str = 'ignore'  # 'ignore': invisible workers are neither missed nor FP


# --- inputs --------------------------------------------------------------------------------
@dataclass
class Truth:
    """Ground truth: revolution records (sorted by ``stamp_ns``) and event records."""

    revolutions: list[dict]
    events: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.revolutions = sorted(self.revolutions, key=lambda r: int(r['stamp_ns']))
        self.stamps = np.array([int(r['stamp_ns']) for r in self.revolutions], dtype=np.int64)

    @property
    def period_ns(self) -> int:
        """Median revolution period (100 ms at 600 rpm)."""
        if len(self.stamps) < 2:
            return 100_000_000
        return int(np.median(np.diff(self.stamps)))

    def index_of(self, stamp_ns: int) -> int | None:
        """Index of the revolution with this stamp (nearest, within half a period)."""
        if len(self.stamps) == 0:
            return None
        i = int(np.searchsorted(self.stamps, stamp_ns))
        best = None
        for j in (i - 1, i):
            if 0 <= j < len(self.stamps) and (
                best is None or abs(self.stamps[j] - stamp_ns) < abs(self.stamps[best] - stamp_ns)
            ):
                best = j
        if best is None or abs(int(self.stamps[best]) - stamp_ns) > self.period_ns // 2:
            return None
        return best

    def events_of(self, kind: str) -> list[dict]:
        """Event records whose ``event`` is ``kind``."""
        return [e for e in self.events if e.get('event') == kind]


def load_truth(path: str | Path) -> Truth:
    """Read the simulator's JSON-lines ground truth."""
    revs, events = [], []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            rec = json.loads(line)
            if 'event' in rec:
                events.append(rec)
            elif 'stamp_ns' in rec and 'objects' in rec:
                revs.append(rec)
    return Truth(revs, events)


@dataclass
class Message:
    """One received message: header stamp, receive time (host ns), one dict per item."""

    stamp_ns: int
    recv_ns: int
    items: list[dict]


@dataclass
class Recording:
    """What the recorder received, per topic, and what ran."""

    messages: dict[str, list[Message]] = field(default_factory=dict)
    nodes: list[str] = field(default_factory=list)  # node names of the graph that ran
    cpu_s: dict[str, float] = field(default_factory=dict)  # CPU seconds per process
    meta: dict[str, Any] = field(default_factory=dict)

    def topic(self, name: str) -> list[Message]:
        """Messages of a topic in receive order (empty when none)."""
        return self.messages.get(name, [])

    def add(self, topic: str, stamp_ns: int, recv_ns: int, items: list[dict]) -> None:
        """Append one message."""
        self.messages.setdefault(topic, []).append(Message(int(stamp_ns), int(recv_ns), items))

    def save(self, path: str | Path) -> None:
        """Write as JSON lines (one meta line, then one line per message)."""
        with open(path, 'w') as f:
            f.write(json.dumps({'kind': 'meta', 'nodes': self.nodes, 'cpu_s': self.cpu_s,
                                'meta': self.meta}) + '\n')
            for topic, msgs in self.messages.items():
                for m in msgs:
                    f.write(json.dumps({'kind': 'msg', 'topic': topic, 'stamp_ns': m.stamp_ns,
                                        'recv_ns': m.recv_ns, 'items': m.items},
                                       default=_json_default) + '\n')

    @classmethod
    def load(cls, path: str | Path) -> Recording:
        """Read what :meth:`save` wrote."""
        rec = cls()
        with open(path) as f:
            for line in f:
                d = json.loads(line)
                if d['kind'] == 'meta':
                    rec.nodes, rec.cpu_s, rec.meta = d['nodes'], d['cpu_s'], d['meta']
                else:
                    rec.add(d['topic'], d['stamp_ns'], d['recv_ns'], d['items'])
        return rec


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f'not JSON serialisable: {type(o).__name__}')


# --- small helpers -------------------------------------------------------------------------
def _f(d: Mapping[str, Any], key: str, default: float = math.nan) -> float:
    """A numeric value of an item (DiagnosticStatus values arrive as strings)."""
    v = d.get(key)
    if v is None or v == '':
        return default
    try:
        return float(v)
    except (TypeError, ValueError):
        return default


def _b(d: Mapping[str, Any], key: str) -> bool:
    v = d.get(key)
    return v is True or (isinstance(v, str) and v.lower() == 'true')


def rotation(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): sensor axes in the site frame (ZYX Euler, rad)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def _pose_rt(pose: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    r = rotation(float(pose.get('yaw', 0.0)), float(pose.get('pitch', 0.0)),
                 float(pose.get('roll', 0.0)))
    t = np.array([float(pose.get('x', 0.0)), float(pose.get('y', 0.0)),
                  float(pose.get('z', 0.0))])
    return r, t


def sensor_to_site(points: np.ndarray, pose: Mapping[str, Any]) -> np.ndarray:
    """(N, 3) sensor-frame points → site frame with the revolution's sensor pose."""
    r, t = _pose_rt(pose)
    return np.asarray(points, dtype=float).reshape(-1, 3) @ r.T + t


def site_to_odom(points: np.ndarray, origin_pose: Mapping[str, Any]) -> np.ndarray:
    """(N, 3) site-frame points → ``odom`` (the sensor pose at the first revolution)."""
    r, t = _pose_rt(origin_pose)
    return (np.asarray(points, dtype=float).reshape(-1, 3) - t) @ r


def match(a_xy: np.ndarray, b_xy: np.ndarray, gate_m: float) -> list[tuple[int, int, float]]:
    """Optimal one-to-one matching of two (N, 2) point sets within ``gate_m`` (Hungarian)."""
    if len(a_xy) == 0 or len(b_xy) == 0:
        return []
    d = np.linalg.norm(a_xy[:, None, :2] - b_xy[None, :, :2], axis=2)
    cost = np.where(d <= gate_m, d, _NEVER)
    rows, cols = linear_sum_assignment(cost)
    return [(int(i), int(j), float(d[i, j]))
            for i, j in zip(rows, cols, strict=True) if d[i, j] <= gate_m]


def _pct(values: Sequence[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def _ratio(num: float, den: float) -> float | None:
    return float(num) / float(den) if den else None


def _status_of(gt: Mapping[str, Any]) -> str:
    """The tracker status a ground-truth worker should carry."""
    if str(gt.get('posture', 'standing')) in ('crouching', 'sitting'):
        return c.TRACK_STATUS_SITTING
    return c.TRACK_STATUS_MOVING if gt.get('moving') else c.TRACK_STATUS_STOPPING


# --- ground truth views ----------------------------------------------------------------------
class _GroundTruth:
    """Per-revolution worker tables, in the site frame and in odom."""

    def __init__(self, truth: Truth, origin_index: int) -> None:
        self.truth = truth
        self.origin_pose = truth.revolutions[origin_index]['sensor_pose']
        self.dropouts = [(int(e['start_ns']), int(e.get('end_ns') or truth.stamps[-1] + 1))
                         for e in truth.events_of('lidar_dropout')]
        self.silent = {int(r['stamp_ns']) for r in truth.revolutions
                       if r.get('lidar_active') is False}
        self.workers: list[list[dict]] = []
        self.odom_xy: list[np.ndarray] = []
        for rev in truth.revolutions:
            ws = [o for o in rev.get('objects', []) if o.get('class') == 'worker']
            self.workers.append(ws)
            xyz = np.array([[o['x_m'], o['y_m'], o.get('z_m', 0.0)] for o in ws], dtype=float)
            self.odom_xy.append(site_to_odom(xyz, self.origin_pose)[:, :2] if len(ws)
                                else np.zeros((0, 2)))

    def in_dropout(self, stamp_ns: int) -> bool:
        """True while the LiDAR is silent (no revolution to score)."""
        return stamp_ns in self.silent or any(s <= stamp_ns < e for s, e in self.dropouts)

    def worker_xy_odom(self, index: int, object_id: str) -> np.ndarray | None:
        for k, o in enumerate(self.workers[index]):
            if o['object_id'] == object_id:
                return self.odom_xy[index][k]
        return None


def _visible(o: Mapping[str, Any]) -> bool:
    return bool(o.get('visible', True)) and int(o.get('n_points', 1) or 0) > 0


def _origin_index(truth: Truth, rec: Recording) -> int:
    """The truth revolution whose sensor pose is ``odom``: the first one the graph processed."""
    for topic in (T_ODOM, T_CANDIDATES, T_TRACKS):
        msgs = rec.topic(topic)
        if msgs:
            idx = truth.index_of(min(m.stamp_ns for m in msgs))
            if idx is not None:
                return idx
    return 0


def _by_stamp(msgs: Iterable[Message]) -> dict[int, Message]:
    """First message per header stamp."""
    out: dict[int, Message] = {}
    for m in msgs:
        out.setdefault(m.stamp_ns, m)
    return out


def _per_revolution(truth: Truth, msgs: Iterable[Message]) -> dict[int, Message]:
    """Truth revolution index -> the message describing it."""
    out: dict[int, Message] = {}
    for stamp, m in sorted(_by_stamp(msgs).items()):
        i = truth.index_of(stamp)
        if i is not None:
            out.setdefault(i, m)
    return out


# --- scan time -----------------------------------------------------------------------------
# A revolution's points are in the sensor frame at each firing's time (no motion compensation,
# like the real sensor); the rotor turns clockwise from azimuth 0 at the revolution stamp. An
# object is seen when the rotor points at it, so the sensor pose (and the object's own
# position) are interpolated to that fraction of the revolution: on a machine swinging at
# 30°/s the sensor turns 3° per revolution, 0.5 m at 10 m range.
def _scan_fraction(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Fraction of the revolution (0..1) when the rotor points at sensor-frame (x, y)."""
    return np.mod(-np.arctan2(y, x), 2 * math.pi) / (2 * math.pi)


def _interp_pose(a: Mapping[str, Any], b: Mapping[str, Any] | None, u: float) -> dict:
    if b is None:
        return dict(a)
    out = {k: float(a.get(k, 0.0)) + u * (float(b.get(k, 0.0)) - float(a.get(k, 0.0)))
           for k in ('x', 'y', 'z', 'pitch', 'roll')}
    dyaw = math.remainder(float(b.get('yaw', 0.0)) - float(a.get('yaw', 0.0)), 2 * math.pi)
    out['yaw'] = float(a.get('yaw', 0.0)) + u * dyaw
    return out


def _scan_time_site(xyz: np.ndarray, rev: dict, nxt: dict | None) -> np.ndarray:
    """(N, 3) sensor-frame centroids -> site frame with the pose at their scan time."""
    if len(xyz) == 0:
        return np.zeros((0, 3))
    u = _scan_fraction(xyz[:, 0], xyz[:, 1])
    pa, pb = rev['sensor_pose'], None if nxt is None else nxt['sensor_pose']
    return np.vstack([sensor_to_site(p[None], _interp_pose(pa, pb, float(f)))
                      for p, f in zip(xyz, u, strict=True)])


def _scan_time_truth(ws: list[dict], rev: dict, nxt: dict | None) -> np.ndarray:
    """(N, 2) site-frame truth positions of ``ws`` at the time the rotor points at them."""
    xy = np.array([[o['x_m'], o['y_m']] for o in ws], dtype=float).reshape(-1, 2)
    if nxt is None or len(ws) == 0:
        return xy
    later = {o['object_id']: o for o in nxt.get('objects', [])}
    r, t = _pose_rt(rev['sensor_pose'])
    local = (np.c_[xy, np.zeros(len(xy))] - t) @ r
    u = _scan_fraction(local[:, 0], local[:, 1])
    for k, o in enumerate(ws):
        b = later.get(o['object_id'])
        if b is not None:
            xy[k] += u[k] * (np.array([b['x_m'], b['y_m']]) - xy[k])
    return xy


# --- sections --------------------------------------------------------------------------------
def score_detection(truth: Truth, gt: _GroundTruth, rec: Recording, cfg: ScoreConfig) -> dict:
    """Worker candidates per revolution against visible ground-truth workers (site frame)."""
    per_rev = _per_revolution(truth, rec.topic(T_CANDIDATES))
    tp = fp = fn = 0
    bucket_seen = bucket_found = 0
    bins = {'standing_within_15m': [0, 0], 'crouching_within_10m': [0, 0]}  # [tp, n]
    revs = 0
    for i, rev in enumerate(truth.revolutions):
        if gt.in_dropout(int(rev['stamp_ns'])):
            continue
        revs += 1
        ws = gt.workers[i]
        msg = per_rev.get(i)
        cands = [] if msg is None else [
            d for d in msg.items if int(d.get('object_class', -1)) == c.CLASS_WORKER]
        cxyz = np.array([[d['x'], d['y'], d['z']] for d in cands], dtype=float).reshape(-1, 3)
        nxt = truth.revolutions[i + 1] if i + 1 < len(truth.revolutions) else None
        c_site = _scan_time_site(cxyz, rev, nxt)
        g_xy = _scan_time_truth(ws, rev, nxt)
        pairs = match(g_xy, c_site[:, :2], cfg.match_radius_m)
        matched_g = {p[0] for p in pairs}
        visible = [_visible(o) for o in ws]
        tp += sum(visible[g] for g in matched_g)
        fp += len(cands) - len(pairs)  # a candidate on an invisible worker is neither
        fn += sum(v and k not in matched_g for k, v in enumerate(visible))
        bucket = next((o for o in rev.get('objects', []) if o.get('class') == 'bucket'), None)
        if msg is not None and bucket is not None and _visible(bucket):
            bucket_seen += 1
            bc = [d for d in msg.items if int(d.get('object_class', -1)) == c.CLASS_BUCKET]
            if bc:
                bxyz = np.array([[d['x'], d['y'], d['z']] for d in bc], dtype=float)
                b_site = _scan_time_site(bxyz, rev, nxt)
                bt = _scan_time_truth([bucket], rev, nxt)[0]
                bucket_found += bool(np.min(np.hypot(*(b_site[:, :2] - bt).T))
                                     <= cfg.bucket_radius_m)
        sp = rev['sensor_pose']
        for k, o in enumerate(ws):
            if not visible[k]:
                continue
            rng = math.hypot(o['x_m'] - sp.get('x', 0.0), o['y_m'] - sp.get('y', 0.0))
            posture = str(o.get('posture', 'standing'))
            upright = posture in ('standing', 'walking')
            key = ('standing_within_15m' if upright and rng <= 15.0 else
                   'crouching_within_10m' if posture == 'crouching' and rng <= 10.0 else None)
            if key:
                bins[key][1] += 1
                bins[key][0] += k in matched_g
    return {
        'precision': _ratio(tp, tp + fp),
        'recall': _ratio(tp, tp + fn),
        'true_positives': tp,
        'false_positives': fp,
        'misses': fn,
        'revolutions_scored': revs,
        'revolutions_with_candidates': len(per_rev),
        'recall_standing_within_15m': _ratio(*bins['standing_within_15m']),
        'recall_crouching_within_10m': _ratio(*bins['crouching_within_10m']),
        # revolutions with the bucket visible in which a bucket candidate lies on it
        'bucket_identified_rate': _ratio(bucket_found, bucket_seen),
    }


def score_odometry(truth: Truth, gt: _GroundTruth, rec: Recording) -> dict:
    """The odometry's pose (odom -> velodyne) against the true sensor pose relative to odom."""
    yaw_err, pos_err = [], []
    r0, t0 = _pose_rt(gt.origin_pose)
    yaw0 = float(gt.origin_pose.get('yaw', 0.0))
    for i, m in _per_revolution(truth, rec.topic(T_ODOM)).items():
        if not m.items:
            continue
        d = m.items[0]
        sp = truth.revolutions[i]['sensor_pose']
        true_xy = site_to_odom(np.array([[sp['x'], sp['y'], sp.get('z', 0.0)]]),
                               gt.origin_pose)[0, :2]
        true_yaw = float(sp.get('yaw', 0.0)) - yaw0
        yaw_err.append(abs(math.degrees(math.remainder(_f(d, 'yaw') - true_yaw, 2 * math.pi))))
        pos_err.append(float(np.hypot(_f(d, 'x') - true_xy[0], _f(d, 'y') - true_xy[1])))
    return {
        'revolutions': len(yaw_err),
        'yaw_error_deg_median': _pct(yaw_err, 50),
        'yaw_error_deg_max': max(yaw_err) if yaw_err else None,
        'position_error_m_median': _pct(pos_err, 50),
        'position_error_m_max': max(pos_err) if pos_err else None,
    }


def _worker_tracks(msg: Message | None) -> list[dict]:
    if msg is None:
        return []
    return [d for d in msg.items
            if str(d.get('class', 'worker')) == 'worker' and _b(d, 'confirmed')
            and not str(d.get('name', '')).startswith('beacon/')
            and math.isfinite(_f(d, 'x_m')) and math.isfinite(_f(d, 'y_m'))]


@dataclass
class _Association:
    """Per scored revolution: ground-truth object id -> (track id, distance)."""

    frames: dict[int, dict[str, tuple[int, float]]] = field(default_factory=dict)


def score_mot(truth: Truth, gt: _GroundTruth, rec: Recording,
              cfg: ScoreConfig) -> tuple[dict, _Association]:
    """CLEAR-MOT and IDF1 (py-motmetrics) of confirmed worker tracks in ``odom``."""
    import motmetrics as mm

    per_rev = _per_revolution(truth, rec.topic(T_TRACKS))
    acc = mm.MOTAccumulator(auto_id=False)
    assoc = _Association()
    tracks_of: dict[int, dict[int, dict]] = {}
    status_ok = status_n = 0
    frames = 0
    # motmetrics 1.4 with current pandas needs numeric object ids.
    oid_num: dict[str, int] = {}
    oid_str: dict[int, str] = {}
    t_first = t_last = None
    for i, rev in enumerate(truth.revolutions):
        stamp = int(rev['stamp_ns'])
        if gt.in_dropout(stamp):
            continue
        frames += 1
        t_first = stamp if t_first is None else t_first
        t_last = stamp
        ws = gt.workers[i]
        tr = _worker_tracks(per_rev.get(i))
        tracks_of[i] = {int(_f(d, 'id')): d for d in tr}
        h_xy = np.array([[_f(d, 'x_m'), _f(d, 'y_m')] for d in tr]).reshape(-1, 2)
        vis = [_visible(o) for o in ws] if cfg.occluded_gt == 'ignore' else [True] * len(ws)
        # A track on an occluded worker is neither a hit nor a false positive.
        drop = {j for g, j, _ in match(gt.odom_xy[i], h_xy, cfg.match_radius_m) if not vis[g]}
        keep_h = [j for j in range(len(tr)) if j not in drop]
        keep_g = [g for g in range(len(ws)) if vis[g]]
        d = np.linalg.norm(gt.odom_xy[i][keep_g][:, None, :] - h_xy[keep_h][None, :, :], axis=2)
        d = np.where(d <= cfg.match_radius_m, d, np.nan)
        for g in keep_g:
            oid = ws[g]['object_id']
            if oid not in oid_num:
                oid_num[oid] = len(oid_num)
                oid_str[oid_num[oid]] = oid
        acc.update([oid_num[ws[g]['object_id']] for g in keep_g],
                   [int(_f(tr[j], 'id')) for j in keep_h], d, frameid=i)
    ev = acc.mot_events
    sq = []
    if len(ev):
        hits = ev[ev['Type'].isin(['MATCH', 'SWITCH'])]
        for (fid, _), row in hits.iterrows():
            oid, hid, dist = oid_str[int(row['OId'])], int(row['HId']), float(row['D'])
            assoc.frames.setdefault(int(fid), {})[oid] = (hid, dist)
            sq.append(dist * dist)
            o = next(o for o in gt.workers[int(fid)] if o['object_id'] == oid)
            tstat = str(tracks_of[int(fid)].get(hid, {}).get('status', ''))
            status_n += 1
            status_ok += tstat == _status_of(o)
    mh = mm.metrics.create()
    names = ['mota', 'motp', 'idf1', 'num_switches', 'num_false_positives', 'num_misses',
             'num_matches', 'num_objects', 'num_unique_objects', 'mostly_tracked',
             'num_fragmentations']
    summ = mh.compute(acc, metrics=names, name='all').iloc[0] if frames else None

    def val(name: str) -> float | None:
        if summ is None:
            return None
        v = float(summ[name])
        return None if math.isnan(v) else v

    duration_min = ((t_last - t_first) + truth.period_ns) / 60e9 if frames else 0.0
    n_workers = val('num_unique_objects') or 0
    switches = val('num_switches')
    out = {
        'mota': val('mota'),
        'motp_m': val('motp'),
        'idf1': val('idf1'),
        'id_switches': None if switches is None else int(switches),
        'false_positives': None if summ is None else int(val('num_false_positives') or 0),
        'misses': None if summ is None else int(val('num_misses') or 0),
        'matches': None if summ is None else int(val('num_matches') or 0),
        'gt_observations': None if summ is None else int(val('num_objects') or 0),
        'fragmentations': None if summ is None else int(val('num_fragmentations') or 0),
        'mostly_tracked': None if summ is None else int(val('mostly_tracked') or 0),
        'workers': int(n_workers),
        'id_switches_per_worker_per_5min': (
            None if switches is None or not n_workers or not duration_min
            else switches / n_workers / (duration_min / 5.0)),
        'position_rmse_m': float(math.sqrt(np.mean(sq))) if sq else None,
        'status_accuracy': _ratio(status_ok, status_n),
        'revolutions_scored': frames,
        'revolutions_with_tracks': len(per_rev),
    }
    return out, assoc


class IdentityTally:
    """
    Identity labels judged as issue 7 defines them, one (worker, track) observation at a time.

    The scorecard and the fusion benches (bench/bench_fusion_sim.py, bench_fusion_bound.py)
    count with this one tally. A label is judged once its track and the worker's beacon were
    seen together for ``warmup_s`` (a new track after an occlusion starts again); wall time
    since the worker was first seen is the older figure (``accuracy_after_first_seen``).
    """

    def __init__(self, warmup_s: float, period_s: float) -> None:
        self.warmup_s = warmup_s
        self.period_s = period_s
        self.first_seen: dict[str, int] = {}  # worker -> first stamp tracked (tagged)
        self.first_right: dict[str, int] = {}
        self.last_seen: dict[str, int] = {}
        self._last_label: dict[str, str] = {}
        self._coobserved: dict[tuple[str, Any], float] = {}  # (worker, track) -> seconds
        self.n = self.ok = self.n_all = self.ok_all = self.n_seen = self.ok_seen = 0
        self.labelled = self.labelled_ok = self.matched = self.matched_ok = self.flips = 0
        self.untagged_labelled_s = 0.0
        self.wrong_s: dict[tuple[str, str], float] = {}  # (true id, carried id) -> seconds

    def add(self, stamp_ns: int, worker: str, track: Any, carried: str, true_id: str) -> None:
        """
        One revolution of ``worker`` on ``track`` carrying ``carried`` ('' for no name).

        ``true_id`` is '' for a person without a tag: any name on it is a wrong name.
        """
        dt = self.period_s
        if not true_id:
            self.untagged_labelled_s += dt if carried else 0.0
            return
        first = self.first_seen.setdefault(worker, stamp_ns)
        self.last_seen[worker] = stamp_ns
        right = carried == true_id
        if right:
            self.first_right.setdefault(worker, stamp_ns)
        elif carried:
            self.wrong_s[(true_id, carried)] = self.wrong_s.get((true_id, carried), 0.0) + dt
        self.n_all += 1
        self.ok_all += right
        if carried:
            self.labelled += 1
            self.labelled_ok += right
            if self._last_label.get(worker) and self._last_label[worker] != carried:
                self.flips += 1
            self._last_label[worker] = carried
        co = self._coobserved[(worker, track)] = self._coobserved.get((worker, track), 0.0) + dt
        if co >= self.warmup_s:
            self.n += 1
            self.ok += right
            self.matched += bool(carried)
            self.matched_ok += right
        if (stamp_ns - first) / 1e9 >= self.warmup_s:
            self.n_seen += 1
            self.ok_seen += right

    def time_to_first_correct_s(self) -> dict[str, float]:
        """Per worker; one never labelled right counts with its whole observed time."""
        out = {w: (self.first_right[w] - self.first_seen[w]) / 1e9 for w in self.first_right}
        out.update({w: (self.last_seen[w] - self.first_seen[w]) / 1e9 + self.period_s
                    for w in self.first_seen if w not in self.first_right})
        return out

    def never_correct(self) -> list[str]:
        """Workers never labelled right."""
        return sorted(w for w in self.first_seen if w not in self.first_right)


def score_identity(truth: Truth, gt: _GroundTruth, rec: Recording, assoc: _Association,
                   cfg: ScoreConfig) -> dict:
    """Identity labels on the tracks matched to ground-truth workers (MOT association)."""
    per_rev = _per_revolution(truth, rec.topic(T_IDENTIFIED))
    tally = IdentityTally(cfg.identity_warmup_s, truth.period_ns / 1e9)
    for i in sorted(assoc.frames):
        stamp = int(truth.revolutions[i]['stamp_ns'])
        msg = per_rev.get(i)
        labels = {} if msg is None else {
            int(_f(d, 'id')): d for d in msg.items
            if math.isfinite(_f(d, 'id')) and not str(d.get('name', '')).startswith('beacon/')}
        objs = {o['object_id']: o for o in gt.workers[i]}
        for oid, (hid, _) in assoc.frames[i].items():
            o = objs[oid]
            lab = labels.get(hid, {})
            carried = (str(lab.get('worker_id', ''))
                       if lab.get('identity') == c.IDENTITY_MATCHED else '')
            true_id = str(o.get('worker_id') or '') if o.get('beacon') else ''
            tally.add(stamp, oid, hid, carried, true_id)
    ttfc = tally.time_to_first_correct_s()
    return {
        'accuracy': _ratio(tally.ok, tally.n),
        'time_to_first_correct_s_median': (float(np.median(list(ttfc.values()))) if ttfc
                                           else None),
        'accuracy_including_warmup': _ratio(tally.ok_all, tally.n_all),
        # the former definition: every revolution from identity_warmup_s after the worker
        # was first tracked, whichever track carries it then
        'accuracy_after_first_seen': _ratio(tally.ok_seen, tally.n_seen),
        'label_precision': _ratio(tally.labelled_ok, tally.labelled),
        'label_flips': tally.flips,
        'workers_scored': len(tally.first_seen),
        'workers_never_correct': len(tally.never_correct()),
        'untagged_labelled_s': tally.untagged_labelled_s,
        'warmup_s': cfg.identity_warmup_s,
    }


def _runs(stamps: Sequence[int], gap_ns: int) -> list[tuple[int, int]]:
    """Group sorted stamps into [first, last] runs split at gaps larger than ``gap_ns``."""
    out: list[tuple[int, int]] = []
    for s in stamps:
        if out and s - out[-1][1] <= gap_ns:
            out[-1] = (out[-1][0], s)
        else:
            out.append((s, s))
    return out


def danger_entries(truth: Truth, cfg: ScoreConfig) -> list[tuple[str, int, int]]:
    """
    Ground-truth entries of a person into the operating machine's motion area.

    Returns (object_id, entry stamp_ns, last inside stamp_ns), merged across short gaps; entries
    shorter than ``min_entry_s`` (a brush along the edge) are left out.
    """
    inside: dict[str, list[int]] = {}
    for rev in truth.revolutions:
        operating = bool((rev.get('machine') or {}).get('operating', True))
        for o in rev.get('objects', []):
            if o.get('class') == 'worker' and o.get('in_motion_area') and operating:
                inside.setdefault(o['object_id'], []).append(int(rev['stamp_ns']))
    gap = int(cfg.danger_merge_gap_s * 1e9) + truth.period_ns
    out = []
    for oid, stamps in inside.items():
        for s, e in _runs(stamps, gap):
            if (e - s) + truth.period_ns >= cfg.min_entry_s * 1e9:
                out.append((oid, s, e))
    return sorted(out, key=lambda x: x[1])


def _alert_items(msg: Message) -> tuple[dict | None, list[dict]]:
    overall, agents = None, []
    for d in msg.items:
        name = str(d.get('name', ''))
        if name == c.OVERALL_STATUS_NAME:
            overall = d
        elif name.startswith('agent/'):
            agents.append(d)
    return overall, agents


def danger_statuses(msgs: Sequence[Message]) -> list[tuple[int, str, float, float]]:
    """The DANGER agent statuses of alert messages: sorted (stamp, track id, x, y) in odom."""
    danger = []
    for m in msgs:
        _, agents = _alert_items(m)
        for a in agents:
            if a.get('level') == c.ALERT_DANGER:
                danger.append((m.stamp_ns, str(a.get('track_id', a.get('name'))),
                               _f(a, 'x_m'), _f(a, 'y_m')))
    return sorted(danger)


def score_alerts(truth: Truth, gt: _GroundTruth, rec: Recording, cfg: ScoreConfig) -> dict:
    """DANGER events against ground-truth motion-area entries; FAULT after a sensor dropout."""
    msgs = sorted(rec.topic(T_ALERTS), key=lambda m: m.recv_ns)
    entries = danger_entries(truth, cfg)
    danger = danger_statuses(msgs)

    def near(stamp: int, x: float, y: float, oid: str) -> bool:
        i = truth.index_of(stamp)
        if i is None:
            return False
        if not (math.isfinite(x) and math.isfinite(y)):
            return True  # no position on the agent: any DANGER counts for any worker
        p = gt.worker_xy_odom(i, oid)
        return p is not None and math.hypot(p[0] - x, p[1] - y) <= cfg.alert_assoc_radius_m

    pre, post = int(cfg.alert_before_s * 1e9), int(cfg.alert_after_s * 1e9)
    latencies, hit = [], 0
    for oid, t_in, t_out in entries:
        first = next((s for s, _, x, y in danger
                      if t_in - pre <= s <= t_out + post and near(s, x, y, oid)), None)
        if first is not None:
            hit += 1
            latencies.append(max(0.0, (first - t_in) / 1e9))  # warned before entry = 0

    # DANGER events: runs of DANGER per agent; true when a worker near it is (about) inside.
    gap = int(cfg.danger_merge_gap_s * 1e9) + truth.period_ns
    by_agent: dict[str, list[tuple[int, float, float]]] = {}
    for s, tid, x, y in danger:
        by_agent.setdefault(tid, []).append((s, x, y))
    n_events = n_true = 0
    for samples in by_agent.values():
        for s0, s1 in _runs([s for s, _, _ in samples], gap):
            n_events += 1
            n_true += any(
                s0 <= s <= s1 and any(t_in - pre <= s <= t_out + post and near(s, x, y, oid)
                                      for oid, t_in, t_out in entries)
                for s, x, y in samples)
    duration_s = (len(truth.stamps) * truth.period_ns) / 1e9
    false_events = n_events - n_true

    # Fault latency: dropout start -> first FAULT alert received.
    fault_lat, recover = [], []
    for start, end in gt.dropouts:
        f = next((m.recv_ns for m in msgs if m.recv_ns >= start and _overall_level(m) ==
                  c.ALERT_FAULT), None)
        if f is not None:
            fault_lat.append((f - start) / 1e9)
            r = next((m.recv_ns for m in msgs if m.recv_ns >= max(end, f) and _overall_level(m)
                      not in (c.ALERT_FAULT, None)), None)
            if r is not None:
                recover.append((r - end) / 1e9)
    levels = [_overall_level(m) for m in msgs]
    coverage = danger_coverage(truth, gt, danger, cfg)
    return {
        'recall': _ratio(hit, len(entries)),
        'danger_coverage': coverage['share'],
        'danger_uncovered_max_s': coverage['longest_gap_s'],
        'precision': _ratio(n_true, n_events),
        'latency_p50_s': _pct(latencies, 50),
        'latency_p95_s': _pct(latencies, 95),
        'false_danger_per_10min': false_events / duration_s * 600.0 if duration_s else None,
        'fault_latency_s': (max(fault_lat) if fault_lat else
                            (math.inf if gt.dropouts and msgs else None)),
        'fault_recovery_s': max(recover) if recover else None,
        'entries': len(entries),
        'entries_alerted': hit,
        'danger_events': n_events,
        'false_danger_events': false_events,
        'dropouts': len(gt.dropouts),
        'alert_messages': len(msgs),
        'fault_messages': sum(lv == c.ALERT_FAULT for lv in levels),
    }


def danger_coverage(truth: Truth, gt: _GroundTruth, danger: list[tuple[int, str, float, float]],
                    cfg: ScoreConfig) -> dict[str, float | None]:
    """
    How much of a worker's time inside the operating machine's motion area was alerted.

    ``recall`` counts an entry as alerted by one DANGER anywhere in it; a worker seen only in
    part (tracked as other for seconds) can stand inside unalerted and the entry still counts.
    Here each revolution of a visible worker inside (LiDAR not in a dropout) counts as covered
    when a DANGER agent of that revolution lies within ``alert_assoc_radius_m`` of him.
    ``danger`` are the (stamp, track id, x, y) DANGER statuses. Returns the covered share and
    the longest run of uncovered revolutions of one worker, in seconds.
    """
    by_rev: dict[int, list[tuple[float, float]]] = {}
    for s, _, x, y in danger:
        i = truth.index_of(s)
        if i is not None:
            by_rev.setdefault(i, []).append((x, y))
    n = hit = 0
    run: dict[str, int] = {}
    longest = 0
    for i, rev in enumerate(truth.revolutions):
        operating = bool((rev.get('machine') or {}).get('operating', True))
        inside = set()
        if operating and not gt.in_dropout(int(rev['stamp_ns'])):
            for o in rev.get('objects', []):
                if o.get('class') != 'worker' or not o.get('in_motion_area') or not _visible(o):
                    continue
                p = gt.worker_xy_odom(i, o['object_id'])
                if p is None:
                    continue
                inside.add(o['object_id'])
                n += 1
                covered = any(not (math.isfinite(x) and math.isfinite(y))
                              or math.hypot(p[0] - x, p[1] - y) <= cfg.alert_assoc_radius_m
                              for x, y in by_rev.get(i, []))
                hit += covered
                run[o['object_id']] = 0 if covered else run.get(o['object_id'], 0) + 1
                longest = max(longest, run[o['object_id']])
        for oid in list(run):
            if oid not in inside:
                del run[oid]  # out of the area (or out of sight): a new run when back
    return {'share': _ratio(hit, n),
            'longest_gap_s': longest * truth.period_ns / 1e9 if n else None}


def _overall_level(m: Message) -> str | None:
    overall, _ = _alert_items(m)
    if overall is None:
        return None
    return str(overall.get('level') or overall.get('message') or '')


# Truth activity kinds -> scored kind. The simulator writes the contract's names
# (contract.ACTIVITY_*, the geofence's); older truth files used its own names, accepted as
# aliases. Kinds without a partner (door states are modifiers, not agent activities) are not
# scored.
ACTIVITY_KINDS = {
    c.ACTIVITY_NEAR_MACHINE: c.ACTIVITY_NEAR_MACHINE,
    c.ACTIVITY_ELEVATOR_GET_ON_OFF: c.ACTIVITY_ELEVATOR_GET_ON_OFF,
    c.ACTIVITY_WAITING_ELEVATOR: c.ACTIVITY_WAITING_ELEVATOR,
    c.ACTIVITY_SITTING: c.ACTIVITY_SITTING,
    # aliases: the simulator's names before the contract had them
    'near_machine': c.ACTIVITY_NEAR_MACHINE,
    'elevator_get_on': c.ACTIVITY_ELEVATOR_GET_ON_OFF,
    'elevator_get_off': c.ACTIVITY_ELEVATOR_GET_ON_OFF,
    'waiting': c.ACTIVITY_WAITING_ELEVATOR,
}


def score_activities(truth: Truth, rec: Recording, cfg: ScoreConfig) -> dict:
    """Activity events (kind + start time) against the scenario's ground-truth events."""
    gt_events = sorted(
        ((ACTIVITY_KINDS[str(e.get('kind', ''))], int(e.get('start_ns', e.get('stamp_ns', 0))))
         for e in truth.events_of('activity') if str(e.get('kind', '')) in ACTIVITY_KINDS),
        key=lambda x: x[1])
    scored = set(ACTIVITY_KINDS.values())
    seen: dict[tuple[str, str, int], int] = {}
    for m in rec.topic(T_ACTIVITIES):
        for d in m.items:
            kind = str(d.get('kind', ''))
            if kind not in scored:
                continue  # the truth does not annotate it (e.g. calling_elevator)
            start = int(_f(d, 'start_ns', m.stamp_ns))
            seen.setdefault((kind, str(d.get('agent_id', '')), start), start)
    pred = sorted(((k, s) for (k, _, _), s in seen.items()), key=lambda x: x[1])
    tol = int(cfg.activity_tolerance_s * 1e9)
    used: set[int] = set()
    matched = 0
    for kind, t in gt_events:
        best = None
        for j, (pk, pt) in enumerate(pred):
            if j in used or pk != kind or abs(pt - t) > tol:
                continue
            if best is None or abs(pt - t) < abs(pred[best][1] - t):
                best = j
        if best is not None:
            used.add(best)
            matched += 1
    kinds = sorted({k for k, _ in gt_events} | {k for k, _ in pred})
    return {
        'precision': _ratio(matched, len(pred)),
        'recall': _ratio(matched, len(gt_events)),
        'gt_events': len(gt_events),
        'events': len(pred),
        'matched': matched,
        'kinds': kinds,
    }


def score_perf(truth: Truth, gt: _GroundTruth, rec: Recording) -> dict:
    """Revolutions, end-to-end latency (last packet sent -> alert received) and CPU."""
    period = truth.period_ns
    n = len(truth.revolutions)

    def send_end(i: int) -> int:
        rev = truth.revolutions[i]
        # The simulator may give the send time of the revolution's last packet; without it,
        # the last packet leaves one revolution period after the stamp (its first point).
        return int(rev.get('last_packet_ns', int(rev['stamp_ns']) + period))

    def stage(topic: str) -> list[float]:
        first: dict[int, int] = {}
        for m in rec.topic(topic):
            stamp = m.stamp_ns
            if topic == T_ALERTS:
                overall, _ = _alert_items(m)
                s = _f(overall or {}, 'revolution_stamp_ns')
                stamp = int(s) if math.isfinite(s) else stamp
            i = truth.index_of(stamp)
            if i is None or gt.in_dropout(int(truth.stamps[i])):
                continue  # no revolution was sent: nothing to be late for
            if i not in first or m.recv_ns < first[i]:
                first[i] = m.recv_ns
        return [(r - send_end(i)) / 1e6 for i, r in first.items()]

    unmatched = {t: sum(truth.index_of(m.stamp_ns) is None for m in rec.topic(t))
                 for t in (T_CANDIDATES, T_TRACKS, T_IDENTIFIED) if rec.topic(t)}
    e2e = stage(T_ALERTS)
    stages = {t: stage(t) for t in (T_CANDIDATES, T_TRACKS, T_IDENTIFIED, T_ALERTS)}
    cpu = {k: v * 1000.0 / n for k, v in sorted(rec.cpu_s.items())} if n else {}
    if cpu:
        cpu['total'] = sum(cpu.values())
    return {
        'revolutions': n,
        'e2e_latency_p50_ms': _pct(e2e, 50),
        'e2e_latency_p99_ms': _pct(e2e, 99),
        'cpu_ms_per_revolution': cpu,
        'stage_latency_p50_ms': {t: _pct(v, 50) for t, v in stages.items() if v},
        'revolutions_out': {t: len(v) for t, v in stages.items()},
        # messages whose stamp is no simulated revolution's (clock re-anchored, or junk)
        'unmatched_stamps': unmatched,
        'send_time_source': ('simulator' if n and 'last_packet_ns' in truth.revolutions[0]
                             else 'estimated: stamp + one revolution period'),
    }


_NULL_SECTION = {
    'detection': ('precision', 'recall'),
    'mot': ('mota', 'motp_m', 'idf1', 'id_switches'),
    'identity': ('accuracy', 'time_to_first_correct_s_median'),
    'alerts': ('recall', 'precision', 'latency_p50_s', 'latency_p95_s',
               'false_danger_per_10min', 'fault_latency_s'),
    'activities': ('precision', 'recall'),
}


def score(truth: Truth, rec: Recording, cfg: ScoreConfig | None = None) -> dict:
    """The whole scorecard; sections whose node did not run hold ``None`` values."""
    cfg = cfg or ScoreConfig()
    if not truth.revolutions:
        raise ValueError('the ground truth has no revolutions')
    gt = _GroundTruth(truth, _origin_index(truth, rec))
    ran = set(rec.nodes)

    def absent(section: str) -> dict:
        needs = ['tracker', 'identity_fusion'] if section == 'identity' else [_NODE_OF[section]]
        missing = [n for n in needs if n not in ran]
        return {k: None for k in _NULL_SECTION[section]} | {
            'note': f'{" and ".join(missing)} did not run'}

    report: dict[str, Any] = {}
    report['detection'] = (score_detection(truth, gt, rec, cfg)
                           if 'extraction' in ran else absent('detection'))
    if 'odometry' in ran:
        report['odometry'] = score_odometry(truth, gt, rec)
    assoc = _Association()
    if 'tracker' in ran:
        report['mot'], assoc = score_mot(truth, gt, rec, cfg)
    else:
        report['mot'] = absent('mot')
    report['identity'] = (score_identity(truth, gt, rec, assoc, cfg)
                          if {'tracker', 'identity_fusion'} <= ran else absent('identity'))
    report['alerts'] = (score_alerts(truth, gt, rec, cfg)
                        if 'geofence' in ran else absent('alerts'))
    report['activities'] = (score_activities(truth, rec, cfg)
                            if 'geofence' in ran else absent('activities'))
    report['perf'] = score_perf(truth, gt, rec)
    return _finite(report)


def _finite(o: Any) -> Any:
    """JSON has no inf/nan: a never-reached latency becomes the string 'never'."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_finite(v) for v in o]
    if isinstance(o, float) and math.isinf(o):
        return 'never'
    if isinstance(o, float) and math.isnan(o):
        return None
    return o
