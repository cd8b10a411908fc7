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

    .venv/bin/python bench/bench_tracker_sim.py --scene fixed_site backhoe_swing crowded
    .venv/bin/python bench/bench_tracker_sim.py --scene backhoe_swing --pose truth none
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
from ros_cw_safety.evaluation.scorecard import T_CANDIDATES, T_TRACKS, Recording, Truth, score  # noqa: E402
from ros_cw_safety.extraction import ExtractionConfig, Extractor  # noqa: E402
from ros_cw_safety.odometry import LidarOdometry, OdometryConfig  # noqa: E402
from ros_cw_safety.tracking import Tracker, TrackerConfig  # noqa: E402
from ros_cw_safety.tracking.tracker import fractional_twist  # noqa: E402
from sim_revolutions import cache_key, load_revolutions, scenario_path  # noqa: E402


def tracker_sets(items: list[str]) -> dict:
    """``key=value`` overrides of TrackerConfig, typed by the field's default."""
    fields = {f.name: f for f in dataclasses.fields(TrackerConfig)}
    out = {}
    for item in items:
        k, v = item.split('=', 1)
        t = type(fields[k].default)
        out[k] = (v.lower() in ('1', 'true', 'yes')) if t is bool else t(v)
    return out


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
    ap.add_argument('--reuse-candidates', action='store_true',
                    help='reuse candidates cached by an earlier run (tracker tuning; stale '
                         'once the extraction changes)')
    args = ap.parse_args()
    cfg = TrackerConfig(**tracker_sets(args.set))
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
            cands, ex_ms = cache[src]
            if variant == 'none':
                poses, twists = [np.eye(4)] * len(revs), [np.zeros(6)] * len(revs)
            rec, tr_ms = track(revs, cands, poses, twists, cfg)
            card = score(truth, rec)
            m, d = card['mot'], card['detection']

            def f(v, fmt='.3f'):
                return 'n/a' if v is None else format(v, fmt)

            print(f'{scene:14s} pose={variant:8s} MOTA={f(m["mota"])} IDF1={f(m["idf1"])} '
                  f'idsw={m["id_switches"]} '
                  f'idsw/worker/5min={f(m["id_switches_per_worker_per_5min"], ".2f")} '
                  f'rmse={f(m["position_rmse_m"])}m status_acc={f(m["status_accuracy"])} '
                  f'fp={m["false_positives"]} miss={m["misses"]} matches={m["matches"]} '
                  f'gt={m["gt_observations"]} workers={m["workers"]} revs={len(revs)} '
                  f'det_precision={f(d["precision"])} det_recall={f(d["recall"])} '
                  f'extract={ex_ms:.1f}ms track={tr_ms:.2f}ms/rev '
                  + ' '.join(f'{k}={v:.1f}' if isinstance(v, float) else f'{k}={v}'
                             for k, v in info.items()), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
