"""
Tracker accuracy on the simulator, offline: Simulator -> Extractor -> pose -> Tracker -> scorecard.

For each scene the revolutions (bench/sim_revolutions.py, cached) go through the extraction core
and the tracker core exactly as the graph runs them, and the track lists are scored with
ros_cw_safety.evaluation.scorecard (py-motmetrics CLEAR-MOT and IDF1, workers matched within
0.5 m in odom, occluded workers neither missed nor false positives). Pose sources::

    truth      the simulator's sensor pose (relative to the first revolution) and twist
    odometry   LidarOdometry on the same revolutions (its pose and twist)
    none       no motion compensation: candidates tracked in the sensor frame (the papers'
               Figure 4 problem on a swinging machine; identical to truth on fixed_site)

The extraction runs with the truth pose (its static map needs one on a moving scanner), or with
the odometry pose for the ``odometry`` variant, so only the tracker's input differs between
``truth`` and ``none``. Targets (issue 6): MOTA >= 0.90, IDF1 >= 0.90, <= 1 identity switch per
worker per 5 min, position RMSE <= 0.15 m, status accuracy >= 90 %.

Where the MOT errors come from: ``--labels truth`` relabels the candidates from the ground truth
(within the match radius of a worker: worker; a worker label elsewhere: other), which removes
the extraction's classification errors and keeps its misses and positions; ``--breakdown``
sorts each miss and false positive (below). ``--alerts`` runs the geofence core on the track
lists (zones.replay, with the geofence parameters the eval gives the scenario) and scores the
alerts (recall, false DANGER events per 10 min, latency, and the DANGER coverage: the share of
revolutions of a visible worker inside the operating motion area with a DANGER agent on him): a
tracker or alert change measured on the whole scene, and on other seeds, without the graph.

    .venv/bin/python bench/bench_tracker_sim.py --scene fixed_site backhoe_swing crowded
    .venv/bin/python bench/bench_tracker_sim.py --scene backhoe_swing --pose truth none
    .venv/bin/python bench/bench_tracker_sim.py --pose truth --labels extraction truth --breakdown
    .venv/bin/python bench/bench_tracker_sim.py --scene fixed_site --pose truth --alerts --seed 1
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pickle
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_odometry_sim import pose_matrix  # noqa: E402
from ros_cw_safety.contract import CLASS_OTHER, CLASS_WORKER  # noqa: E402
from ros_cw_safety.evaluation.scorecard import (  # noqa: E402
    T_CANDIDATES,
    T_ODOM,
    T_TRACKS,
    Recording,
    ScoreConfig,
    Truth,
    _GroundTruth,
    _visible,
    match,
    score,
)
from ros_cw_safety.extraction import ExtractionConfig, Extractor  # noqa: E402
from ros_cw_safety.odometry import LidarOdometry, OdometryConfig  # noqa: E402
from ros_cw_safety.tracking import Tracker, TrackerConfig  # noqa: E402
from ros_cw_safety.tracking.tracker import fractional_twist  # noqa: E402
from sim_revolutions import (  # noqa: E402
    cache_key,
    config_overrides,
    load_revolutions,
    scenario_path,
)


def truth_poses(revs) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Sensor poses in odom (the first revolution's) and twists from consecutive revolutions."""
    inv0 = np.linalg.inv(pose_matrix(revs[0].truth['sensor_pose']))
    poses = [inv0 @ pose_matrix(r.truth['sensor_pose']) for r in revs]
    twists = []
    for k in range(len(revs)):
        a, b = (k - 1, k) if k + 1 == len(revs) else (k, k + 1)
        dt = (revs[b].stamp_ns - revs[a].stamp_ns) * 1e-9
        twists.append(fractional_twist(np.linalg.inv(poses[a]) @ poses[b], dt))
    return poses, twists


def odometry_poses(revs, threads: int) -> tuple[list[np.ndarray], list[np.ndarray], dict]:
    """LidarOdometry poses and twists (and a summary of its health)."""
    odo = LidarOdometry(OdometryConfig(max_num_threads=threads))
    poses, twists, ms = [], [], []
    for r in revs:
        t = time.perf_counter()
        res = odo.register(r.points, r.stamp_ns)
        ms.append((time.perf_counter() - t) * 1e3)
        poses.append(res.pose)
        twists.append(np.r_[res.linear_velocity, res.angular_velocity])
    c = odo.counters
    return poses, twists, {'odometry_ms_median': float(np.median(ms)), 'resets': c.resets,
                           'degenerate': c.degenerate}


def extract(revs, poses, moving: bool) -> tuple[list[np.ndarray], float]:
    """Candidates per revolution (the extraction core, with the pose on a moving scanner)."""
    cfg = ExtractionConfig()
    if moving:
        cfg = dataclasses.replace(cfg, background=dataclasses.replace(cfg.background,
                                                                      mode='odometry'))
    ex = Extractor(cfg)
    out, ms = [], []
    for r, p in zip(revs, poses, strict=True):
        t = time.perf_counter()
        out.append(ex.process(r.points, r.stamp_ns, p if moving else None).candidates)
        ms.append((time.perf_counter() - t) * 1e3)
    return out, float(np.median(ms))


def _cached_extract(scene, src, revs, poses, moving, reuse: bool, seed: int = 0):
    # Keyed by the scenario's content too: a changed scenario gives other revolutions.
    f = Path(os.environ.get('CW_SIM_CACHE', '/tmp/cw_sim_cache')) / \
        f'candidates_{cache_key(scene, seed)}_{src}_{len(revs)}.pkl'
    if reuse and f.exists():
        return pickle.loads(f.read_bytes())
    out = extract(revs, poses, moving)
    f.write_bytes(pickle.dumps(out))
    return out


def track(revs, cands, poses, twists, cfg: TrackerConfig) -> tuple[Recording, float]:
    """The tracker over the revolutions; a Recording of its track lists for the scorecard."""
    tracker = Tracker(cfg)
    rec = Recording(nodes=['tracker', 'extraction'])
    ms = []
    for r, c, p, tw in zip(revs, cands, poses, twists, strict=True):
        rec.add(T_CANDIDATES, r.stamp_ns, r.stamp_ns,
                [dict(zip(c.dtype.names, row.tolist(), strict=True)) for row in c])
        t = time.perf_counter()
        tracks = tracker.update(c, r.stamp_ns, p, tw)
        ms.append((time.perf_counter() - t) * 1e3)
        rec.add(T_TRACKS, r.stamp_ns, r.stamp_ns,
                [{'name': f'track/{t.id}', **t.values()} for t in tracks])
    return rec, float(np.median(ms))


def alerts_card(scene: str, truth: Truth, rec: Recording, poses, sets: list[str]) -> dict:
    """The scorecard's alerts section of the geofence core run on ``rec``'s track lists."""
    import json

    from ros_cw_safety.evaluation.runner import scenario_parameters
    from ros_cw_safety.zones.replay import _config, replay

    params = json.loads(json.dumps(scenario_parameters(scene).get('geofence', {})))
    for item in sets:
        key, _, val = item.partition('=')
        *sections, name = key.split('.')
        node = params
        for sec in sections:
            node = node.setdefault(sec, {})
        node[name] = json.loads(val) if val[:1] in '-0123456789tf[' else val
    odom = Recording(dict(rec.messages), list(rec.nodes))
    odom.messages[T_ODOM] = []
    for m, p in zip(rec.topic(T_TRACKS), poses, strict=True):
        # The sensor pose as the odometry node gives it (x, y, yaw in odom).
        odom.add(T_ODOM, m.stamp_ns, m.recv_ns - 1, [
            {'x': float(p[0, 3]), 'y': float(p[1, 3]), 'z': float(p[2, 3]),
             'yaw': float(np.arctan2(p[1, 0], p[0, 0]))}])
    odom.nodes.append('geofence')
    alerted = replay(odom, _config(params))
    return dict(score(truth, alerted)['alerts'])  # danger_coverage from the scorecard


def _odom_xy(c: np.ndarray, pose: np.ndarray) -> np.ndarray:
    xyz = np.stack([c['x'], c['y'], c['z']], axis=1).astype(float).reshape(-1, 3)
    return (xyz @ pose[:3, :3].T + pose[:3, 3])[:, :2]


def truth_labels(cands, poses, gt: _GroundTruth, radius_m: float) -> list[np.ndarray]:
    """Candidates relabelled from the truth: worker near a worker, a worker elsewhere other."""
    out = []
    for i, (c, p) in enumerate(zip(cands, poses, strict=True)):
        c = c.copy()
        if len(c):
            g = gt.odom_xy[i]
            d = (np.linalg.norm(_odom_xy(c, p)[:, None] - g[None], axis=2).min(axis=1)
                 if len(g) else np.full(len(c), np.inf))
            near = d <= radius_m
            c['object_class'][~near & (c['object_class'] == CLASS_WORKER)] = CLASS_OTHER
            c['object_class'][near] = CLASS_WORKER
        out.append(c)
    return out


def breakdown(truth: Truth, rec: Recording, cands, poses) -> dict[str, int]:
    """
    Each MOT miss and false positive by cause, matched as the scorecard matches.

    Misses (a visible worker without a confirmed worker track within the radius):
    ``no_candidate`` (no candidate of any class near it: extraction), ``class`` (a track near it
    whose class vote is not worker, mostly from the extraction's labels), ``tentative`` (its
    track is not confirmed yet), ``track_off`` (the nearest track is within 1.5 m but off),
    ``taken`` (the track near it is matched to another worker), ``other``. False positives:
    ``coast_near_hidden`` (a coasting track within 1.5 m of an occluded worker: a prediction
    off by more than the radius), ``coast`` (coasting elsewhere), ``seen`` (a detected track
    on no worker: a part labelled worker). Needs the recording with tentative tracks too.
    """
    import motmetrics as mm

    r = ScoreConfig().match_radius_m
    gt = _GroundTruth(truth, 0)
    per = {m.stamp_ns: m.items for m in rec.topic(T_TRACKS)}
    acc = mm.MOTAccumulator(auto_id=False)
    oid_num: dict[str, int] = {}
    frames = []
    for i, rev in enumerate(truth.revolutions):
        items = per.get(int(rev['stamp_ns']), [])
        tr = [t for t in items if t['confirmed'] and t['class'] == 'worker']
        ws = gt.workers[i]
        h = np.array([[t['x_m'], t['y_m']] for t in tr]).reshape(-1, 2)
        vis = [_visible(o) for o in ws]
        drop = {j for g, j, _ in match(gt.odom_xy[i], h, r) if not vis[g]}
        kh = [j for j in range(len(tr)) if j not in drop]
        kg = [g for g in range(len(ws)) if vis[g]]
        d = np.linalg.norm(gt.odom_xy[i][kg][:, None] - h[kh][None], axis=2)
        for g in kg:
            oid_num.setdefault(ws[g]['object_id'], len(oid_num))
        acc.update([oid_num[ws[g]['object_id']] for g in kg], [tr[j]['id'] for j in kh],
                   np.where(d <= r, d, np.nan), frameid=i)
        frames.append((ws, tr, items))
    oid_str = {v: k for k, v in oid_num.items()}
    out = dict.fromkeys(['miss_no_candidate', 'miss_class', 'miss_tentative', 'miss_track_off',
                         'miss_taken', 'miss_other', 'fp_coast_near_hidden', 'fp_coast',
                         'fp_seen'], 0)
    for (fid, _), ev in acc.mot_events.iterrows():
        i = int(fid)
        ws, tr, items = frames[i]
        if ev['Type'] == 'MISS':
            oid = oid_str[int(ev['OId'])]
            g = gt.odom_xy[i][next(k for k, o in enumerate(ws) if o['object_id'] == oid)]
            dc = np.linalg.norm(_odom_xy(cands[i], poses[i]) - g, axis=1)
            near = sorted(((float(np.hypot(t['x_m'] - g[0], t['y_m'] - g[1])), t)
                           for t in items), key=lambda a: a[0])
            if not (dc <= r).any():
                key = 'no_candidate'
            elif near and near[0][0] <= r:
                t = near[0][1]
                key = ('tentative' if not t['confirmed'] else
                       'class' if t['class'] != 'worker' else 'taken')
            elif near and near[0][0] <= 1.5:
                key = 'track_off'
            else:
                key = 'other'
            out[f'miss_{key}'] += 1
        elif ev['Type'] == 'FP':
            t = next(t for t in tr if t['id'] == int(ev['HId']))
            hidden = [gt.odom_xy[i][k] for k, o in enumerate(ws) if not _visible(o)]
            close = any(np.hypot(t['x_m'] - x, t['y_m'] - y) <= 1.5 for x, y in hidden)
            out['fp_' + ('seen' if not t['occluded'] else
                         'coast_near_hidden' if close else 'coast')] += 1
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--scene', nargs='+', default=['fixed_site', 'backhoe_swing', 'crowded'])
    ap.add_argument('--pose', nargs='+', default=['truth', 'odometry', 'none'],
                    choices=['truth', 'odometry', 'none'])
    ap.add_argument('--set', nargs='*', default=[], metavar='KEY=VALUE',
                    help='TrackerConfig overrides, e.g. occlusion_hold_s=5')
    ap.add_argument('--revolutions', type=int, default=None, help='default: the whole scene')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--threads', type=int, default=1)
    ap.add_argument('--labels', nargs='+', default=['extraction'], choices=['extraction', 'truth'],
                    help='candidate classes: the extraction\'s, or from the ground truth')
    ap.add_argument('--breakdown', action='store_true',
                    help='sort the misses and false positives by cause')
    ap.add_argument('--alerts', action='store_true',
                    help='also run the geofence core on the tracks and score the alerts')
    ap.add_argument('--geofence-set', nargs='*', default=[], metavar='SECTION.FIELD=VALUE',
                    help='geofence overrides for --alerts, e.g. alert.hysteresis_m=0.5')
    ap.add_argument('--reuse-candidates', action='store_true',
                    help='reuse candidates cached by an earlier run (tracker tuning; stale '
                         'once the extraction changes)')
    args = ap.parse_args()
    cfg = TrackerConfig(**config_overrides(TrackerConfig, args.set))
    if args.breakdown:  # the scorecard scores confirmed tracks only; the breakdown needs all
        cfg = dataclasses.replace(cfg, report_tentative=True)
    print(f'load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}; tracker overrides '
          f'{args.set or "none"}', flush=True)
    for scene in args.scene:
        revs = load_revolutions(scene, seed=args.seed, n=args.revolutions)
        import yaml

        moving = yaml.safe_load(scenario_path(scene).read_text())['sensor'].get(
            'mount', 'fixed') == 'machine'
        truth = Truth([r.truth for r in revs])
        tp, tt = truth_poses(revs)
        cache: dict[str, tuple] = {}
        for variant in args.pose:
            info = {}
            if variant == 'odometry':
                poses, twists, info = odometry_poses(revs, args.threads)
                src = 'odometry'
            else:
                poses, twists = tp, tt
                src = 'truth'
            if src not in cache:
                cache[src] = _cached_extract(scene, src, revs, poses, moving,
                                             args.reuse_candidates, args.seed)
            extracted, ex_ms = cache[src]
            if variant == 'none':
                poses, twists = [np.eye(4)] * len(revs), [np.zeros(6)] * len(revs)
            for labels in args.labels:
                cands = extracted if labels == 'extraction' else truth_labels(
                    extracted, tp, _GroundTruth(truth, 0), ScoreConfig().match_radius_m)
                rec, tr_ms = track(revs, cands, poses, twists, cfg)
                card = score(truth, rec)
                print_line(scene, variant, labels, card, len(revs), ex_ms, tr_ms, info)
                if args.alerts:
                    a = alerts_card(scene, truth, rec, poses, args.geofence_set)
                    print('  alerts ' + ' '.join(f'{k}={a.get(k)}' for k in (
                        'recall', 'entries', 'danger_events', 'false_danger_events',
                        'false_danger_per_10min', 'latency_p95_s', 'danger_coverage',
                        'danger_uncovered_max_s')),
                        flush=True)
                if args.breakdown:
                    print('  breakdown ' + ' '.join(
                        f'{k}={v}' for k, v in breakdown(truth, rec, cands, tp).items()),
                        flush=True)
    return 0


def print_line(scene: str, variant: str, labels: str, card: dict, n_revs: int, ex_ms: float,
               tr_ms: float, info: dict) -> None:
    """One scorecard line of a scene, pose source and label source."""
    m, d = card['mot'], card['detection']

    def f(v, fmt='.3f'):
        return 'n/a' if v is None else format(v, fmt)

    print(f'{scene:14s} pose={variant:8s} labels={labels:10s} MOTA={f(m["mota"])} '
          f'IDF1={f(m["idf1"])} '
          f'idsw={m["id_switches"]} '
          f'idsw/worker/5min={f(m["id_switches_per_worker_per_5min"], ".2f")} '
          f'rmse={f(m["position_rmse_m"])}m status_acc={f(m["status_accuracy"])} '
          f'fp={m["false_positives"]} miss={m["misses"]} matches={m["matches"]} '
          f'gt={m["gt_observations"]} workers={m["workers"]} revs={n_revs} '
          f'det_precision={f(d["precision"])} det_recall={f(d["recall"])} '
          f'extract={ex_ms:.1f}ms track={tr_ms:.2f}ms/rev '
          + ' '.join(f'{k}={v:.1f}' if isinstance(v, float) else f'{k}={v}'
                     for k, v in info.items()), flush=True)


if __name__ == '__main__':
    sys.exit(main())
