"""Tracker ms per revolution with N walking workers (target <= 1 ms with 20 tracks)."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test' / 'tracking'))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_cw_safety.tracking import ASSOCIATION_HUNGARIAN, Tracker, TrackerConfig  # noqa: E402
from sim_revolutions import config_overrides  # noqa: E402
from tracking_synthetic import candidates, stamp  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--tracks', type=int, default=20)
    ap.add_argument('--revolutions', type=int, default=600)
    ap.add_argument('--association', default=ASSOCIATION_HUNGARIAN)
    ap.add_argument('--hidden', type=int, default=0,
                    help='this many of the workers are out of sight 2 s of every 4 s (staggered): '
                         'their tracks coast, and the shadow test runs on them')
    ap.add_argument('--twist', action='store_true',
                    help='with a 30 deg/s swing twist (per-candidate scan-time poses)')
    ap.add_argument('--set', nargs='*', default=[], metavar='KEY=VALUE',
                    help='TrackerConfig overrides, e.g. coast_shadow_test=false')
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    p0 = rng.uniform(-20, 20, (args.tracks, 2))
    v = rng.uniform(-1.2, 1.2, (args.tracks, 2))
    tracker = Tracker(TrackerConfig(association=args.association,
                                    **config_overrides(TrackerConfig, args.set)))
    frames = []
    for k in range(args.revolutions):
        xy = p0 + v * 0.1 * k + rng.normal(0, 0.05, p0.shape)
        seen = [i >= args.hidden or (k + 7 * i) % 40 < 20 for i in range(args.tracks)]
        frames.append(candidates([tuple(p) for p, s in zip(xy, seen, strict=True) if s]))
    times, cpu = [], []
    twist = np.array([0.0, 0.0, 0.0, 0.0, 0.0, math.radians(30.0)]) if args.twist else None
    for k, f in enumerate(frames):
        t, c = time.perf_counter(), time.thread_time()
        out = tracker.update(f, stamp(k), np.eye(4), twist)
        cpu.append(time.thread_time() - c)
        times.append(time.perf_counter() - t)
    ms = np.array(times[10:]) * 1e3
    cpu_ms = np.array(cpu[10:]) * 1e3
    # Wall time suffers from the other processes on a shared machine; the thread CPU time is
    # the tracker's own cost.
    print(f'tracks={len(out)} hidden={args.hidden} association={args.association} '
          f'twist={args.twist} '
          f'revolutions={len(ms)} median={np.median(ms):.3f} ms p95={np.percentile(ms, 95):.3f} '
          f'ms cpu_median={np.median(cpu_ms):.3f} ms ids_born={tracker.counters.tracks_born} '
          f'load={os.getloadavg()[0]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
