"""Tracker ms per revolution with N walking workers (target <= 1 ms with 20 tracks)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test' / 'tracking'))
from ros_cw_safety.tracking import ASSOCIATION_HUNGARIAN, Tracker, TrackerConfig  # noqa: E402
from tracking_synthetic import candidates, stamp  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--tracks', type=int, default=20)
    ap.add_argument('--revolutions', type=int, default=600)
    ap.add_argument('--association', default=ASSOCIATION_HUNGARIAN)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    p0 = rng.uniform(-20, 20, (args.tracks, 2))
    v = rng.uniform(-1.2, 1.2, (args.tracks, 2))
    tracker = Tracker(TrackerConfig(association=args.association))
    frames = [candidates([tuple(p) for p in p0 + v * 0.1 * k
                          + rng.normal(0, 0.05, p0.shape)]) for k in range(args.revolutions)]
    times = []
    for k, f in enumerate(frames):
        t = time.perf_counter()
        out = tracker.update(f, stamp(k), np.eye(4))
        times.append(time.perf_counter() - t)
    ms = np.array(times[10:]) * 1e3
    print(f'tracks={len(out)} association={args.association} revolutions={len(ms)} '
          f'median={np.median(ms):.3f} ms p95={np.percentile(ms, 95):.3f} ms '
          f'ids_born={tracker.counters.tracks_born}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
