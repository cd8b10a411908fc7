"""
Odometry accuracy on the simulator: yaw error after a 360 deg swing and back, translation drift.

Scenes (bench/sim_revolutions.py caches the simulated revolutions)::

    odometry_swing360_site  upper structure swinging +360 deg and back (40 s) on a site with
                            cabins, a container, stacks and hoarding around it
    odometry_travel_site    24 m of travel at 1 m/s on such a site, then digging
    odometry_swing360, odometry_travel   the same on the bare sites of the shipped scenarios
                            (a truck, posts, cones): too little vertical structure, every
                            revolution is flagged degenerate and yaw is not observable
    backhoe_swing           the shipped scenario: dig-swing-dump cycles of 95 deg (60 s)

Targets (issue 6): |yaw error| <= 1 deg after the 360 deg swing and back; translation error
<= 1 % of the distance travelled. Truth: the simulator's sensor pose at each revolution's
first firing (the revolution stamp), relative to the first revolution (odom).

Variants: ``wrapper`` (LidarOdometry with the given settings), ``exclude-labels`` (the same
with every point on a worker, the bucket or the machine's front removed using the simulator's
labels: the upper bound of excluding tracked movers), ``raw`` (kiss_icp.KissICP, its pose at
the revolution's last point compared with the truth there).

    .venv/bin/python bench/bench_odometry_sim.py
    .venv/bin/python bench/bench_odometry_sim.py --scene odometry_travel_site --variants wrapper \
        --set voxel_size_m=0.5 max_points_per_voxel=20
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_cw_safety.odometry import LidarOdometry, OdometryConfig  # noqa: E402
from sim_revolutions import config_overrides, load_revolutions  # noqa: E402

MOVER_CLASSES = ('worker', 'bucket', 'machine')


def pose_matrix(p: dict) -> np.ndarray:
    """4x4 site <- sensor of a truth ``sensor_pose`` (level mount: yaw only)."""
    c, s = math.cos(p['yaw']), math.sin(p['yaw'])
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:3, 3] = [p['x'], p['y'], p['z']]
    return out


def yaw_of(m: np.ndarray) -> float:
    """Yaw (rad) of a 4x4 pose."""
    return math.atan2(m[1, 0], m[0, 0])


def truth_track(revs) -> tuple[list[np.ndarray], np.ndarray]:
    """Truth poses relative to the first revolution, and the cumulative path length (m)."""
    t0 = np.linalg.inv(pose_matrix(revs[0].truth['sensor_pose']))
    poses = [t0 @ pose_matrix(r.truth['sensor_pose']) for r in revs]
    steps = [0.0] + [float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
                     for a, b in zip(poses, poses[1:], strict=False)]
    return poses, np.cumsum(steps)


def report(scene: str, name: str, truths, path, poses, ms, extra: str = '') -> dict:
    """Print and return the accuracy numbers of one run."""
    yaw_err = np.array([math.degrees(yaw_of(np.linalg.inv(t) @ p))
                        for t, p in zip(truths, poses, strict=True)])
    trans_err = np.array([np.linalg.norm(p[:3, 3] - t[:3, 3])
                          for t, p in zip(truths, poses, strict=True)])
    # Unwrapped truth yaw, to say how far the scanner turned.
    turned = np.degrees(np.abs(np.diff(np.unwrap([yaw_of(t) for t in truths])))).sum()
    drift = 100.0 * trans_err[-1] / path[-1] if path[-1] > 1.0 else math.nan
    worst_drift = 100.0 * max(trans_err[k] / path[k] for k in range(len(path)) if path[k] > 5.0) \
        if path[-1] > 5.0 else math.nan
    out = dict(final_yaw_err_deg=yaw_err[-1], worst_yaw_err_deg=np.abs(yaw_err).max(),
               final_trans_err_m=trans_err[-1], path_m=path[-1], drift_pct=drift,
               ms_median=float(np.median(ms)))
    print(f'{scene:18s} {name:15s} turned={turned:6.0f}deg final_yaw_err={yaw_err[-1]:+.3f}deg '
          f'worst_yaw_err={out["worst_yaw_err_deg"]:.3f}deg '
          f'final_trans_err={trans_err[-1]:.3f}m path={path[-1]:.1f}m drift={drift:.2f}% '
          f'worst_drift(>5m)={worst_drift:.2f}% median={np.median(ms):.1f}ms/rev '
          f'p95={np.percentile(ms, 95):.1f}ms {extra}', flush=True)
    return out


def run_wrapper(scene, revs, truths, path, cfg: OdometryConfig, exclude: bool, name: str):
    """LidarOdometry over the revolutions (optionally without labelled movers)."""
    odo = LidarOdometry(cfg)
    poses, ms = [], []
    for r in revs:
        pts = r.points
        if exclude:
            pts = pts[~np.isin(r.point_class, MOVER_CLASSES)]
        t = time.perf_counter()
        res = odo.register(pts, r.stamp_ns)
        ms.append((time.perf_counter() - t) * 1e3)
        poses.append(res.pose)
    c = odo.counters
    return report(scene, name, truths, path, poses, ms,
                  f'resets={c.resets} degenerate={c.degenerate}')


def run_raw(scene, revs, cfg: OdometryConfig):
    """kiss_icp.KissICP with the same data settings; its pose is at each revolution's end."""
    from kiss_icp.config.parser import load_config
    from kiss_icp.kiss_icp import KissICP

    kc = load_config(None)
    kc.data.max_range, kc.data.min_range = cfg.max_range_m, cfg.min_range_m
    kc.data.deskew = cfg.deskew
    kc.mapping.voxel_size = cfg.voxel_size_m
    kc.mapping.max_points_per_voxel = cfg.max_points_per_voxel
    kc.adaptive_threshold.initial_threshold = cfg.initial_threshold_m
    kc.adaptive_threshold.min_motion_th = cfg.min_motion_m
    kc.registration.max_num_threads = cfg.max_num_threads
    kiss = KissICP(kc)
    # Truth at the end of each revolution = the next revolution's first firing.
    truths, path = truth_track(revs)
    poses, ms = [], []
    for r in revs[:-1]:
        xyz = np.stack([r.points['x'], r.points['y'], r.points['z']], 1).astype(np.float64)
        ts = r.points['time'].astype(np.float64)
        t = time.perf_counter()
        kiss.register_frame(xyz, ts)
        ms.append((time.perf_counter() - t) * 1e3)
        poses.append(np.array(kiss.last_pose))
    # KISS-ICP's odom is the end of the first revolution: express the truth the same way.
    ref = np.linalg.inv(truths[1])
    raw_truths = [ref @ t for t in truths[1:]]
    return report(scene, 'raw kiss-icp', raw_truths, path[1:] - path[1], poses, ms)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--scene', nargs='+', default=['odometry_swing360_site',
                                                   'odometry_travel_site', 'backhoe_swing'])
    ap.add_argument('--variants', nargs='+', default=['wrapper', 'exclude-labels', 'raw'],
                    choices=['wrapper', 'exclude-labels', 'raw'])
    ap.add_argument('--set', nargs='*', default=[], metavar='KEY=VALUE',
                    help='OdometryConfig overrides, e.g. voxel_size_m=0.5')
    ap.add_argument('--threads', type=int, default=1)
    ap.add_argument('--revolutions', type=int, default=None, help='default: the whole scene')
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args()
    cfg = OdometryConfig(**{'max_num_threads': args.threads,
                            **config_overrides(OdometryConfig, args.set)})
    print(f'load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}; '
          f'config: {dataclasses.asdict(cfg)}', flush=True)
    for scene in args.scene:
        revs = load_revolutions(scene, seed=args.seed, n=args.revolutions)
        truths, path = truth_track(revs)
        if 'wrapper' in args.variants:
            run_wrapper(scene, revs, truths, path, cfg, False, 'wrapper')
        if 'exclude-labels' in args.variants:
            run_wrapper(scene, revs, truths, path, cfg, True, 'exclude-labels')
        if 'raw' in args.variants:
            run_raw(scene, revs, cfg)
    return 0


if __name__ == '__main__':
    sys.exit(main())
