"""
Odometry accuracy and ms per revolution, against the raw kiss-icp pipeline on the same clouds.

Scenes come from the synthetic VLP-16 ray caster (test/odometry/odometry_synthetic.py):
``swing``: 360 deg and back (targets: yaw error <= 1 deg, drift <= 1 % of the path);
``drive``: 2 m/s with a 5 deg/s turn; ``truck``: swing with a truck driving past, run with
the adaptive threshold alone and with the truck excluded (mover cylinders from truth).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test' / 'odometry'))
from odometry_synthetic import (  # noqa: E402
    REVOLUTION_S,
    SyntheticSite,
    drive_pose,
    relative,
    swing_pose,
    yaw_of,
)
from ros_cw_safety.odometry import LidarOdometry, OdometryConfig  # noqa: E402


def _truck(t: float):
    return ((-20.0 + 3.0 * t, -6.0, 1.5), (7.0, 2.5, 3.0))


def run(scene: str, swing_s: float, n_azimuth: int, threads: int) -> None:
    if scene == 'drive':
        site = SyntheticSite(drive_pose(2.0, math.radians(5.0)), n_azimuth=n_azimuth)
        n = int(swing_s / REVOLUTION_S)
    else:
        movers = [_truck] if scene == 'truck' else []
        site = SyntheticSite(swing_pose(swing_s), movers=movers, n_azimuth=n_azimuth)
        n = int(2 * swing_s / REVOLUTION_S) + 3
    revs = [site.revolution(k * REVOLUTION_S) for k in range(n)]
    truths = [relative(site.sensor_pose(0.0), site.sensor_pose(k * REVOLUTION_S))
              for k in range(n)]
    path = sum(np.linalg.norm(b[:3, 3] - a[:3, 3]) for a, b in zip(truths, truths[1:],
                                                                   strict=False))
    variants = [('wrapper', False)] + ([('wrapper+exclusion', True)] if scene == 'truck' else [])
    for name, exclude in variants:
        odo = LidarOdometry(OdometryConfig(max_num_threads=threads, exclude_movers=exclude))
        ms, worst = [], 0.0
        for k, pts in enumerate(revs):
            c, s = _truck(k * REVOLUTION_S + 0.05)
            movers = np.array([[c[0], c[1], 0.5 * math.hypot(s[0], s[1]) + 0.3]]) \
                if scene == 'truck' else None
            # Truth is in the site frame; odom = the first revolution's sensor pose.
            if movers is not None:
                m0 = np.linalg.inv(site.sensor_pose(0.0)) @ np.r_[movers[0, :2], 0.0, 1.0]
                movers[0, :2] = m0[:2]
            t = time.perf_counter()
            r = odo.register(pts, 10**18 + k * 10**8, movers)
            ms.append((time.perf_counter() - t) * 1e3)
            worst = max(worst, abs(math.degrees(yaw_of(relative(truths[k], r.pose)))))
        err = relative(truths[-1], r.pose)
        print(f'{scene:6s} {name:18s} final_yaw_err={math.degrees(yaw_of(err)):+.3f} deg '
              f'worst_yaw_err={worst:.2f} deg trans_err={np.linalg.norm(err[:3, 3]):.3f} m '
              f'path={path:.1f} m drift={100 * np.linalg.norm(err[:3, 3]) / path:.2f} % '
              f'median={np.median(ms):.1f} ms/rev resets={odo.counters.resets}')
    # The raw pipeline on the same clouds (times normalised like its ROS wrapper).
    from kiss_icp.config.parser import load_config
    from kiss_icp.kiss_icp import KissICP

    cfg = load_config(None)
    cfg.data.max_range, cfg.data.min_range = 100.0, 2.0
    cfg.mapping.voxel_size = 1.0
    cfg.registration.max_num_threads = threads
    kiss = KissICP(cfg)
    ms = []
    for pts in revs:
        xyz = np.stack([pts['x'], pts['y'], pts['z']], 1).astype(np.float64)
        ts = pts['time'].astype(np.float64)
        t = time.perf_counter()
        kiss.register_frame(xyz, ts)
        ms.append((time.perf_counter() - t) * 1e3)
    # Raw KISS-ICP reports the pose at the revolution's last point.
    err = relative(relative(site.sensor_pose(0.0), site.sensor_pose(n * REVOLUTION_S)),
                   kiss.last_pose)
    print(f'{scene:6s} {"raw kiss-icp":18s} final_yaw_err={math.degrees(yaw_of(err)):+.3f} deg '
          f'median={np.median(ms):.1f} ms/rev')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--scene', choices=('swing', 'drive', 'truck'), nargs='+',
                    default=['swing', 'drive', 'truck'])
    ap.add_argument('--swing-s', type=float, default=10.0, help='s per 360 deg (drive: length)')
    ap.add_argument('--azimuths', type=int, default=1800, help='per revolution (VLP-16: 1800)')
    ap.add_argument('--threads', type=int, default=1)
    args = ap.parse_args()
    for scene in args.scene:
        run(scene, args.swing_s, args.azimuths, args.threads)
    return 0


if __name__ == '__main__':
    sys.exit(main())
