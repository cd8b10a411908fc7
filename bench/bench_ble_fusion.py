"""
Synthetic-series evaluation of identity fusion (no ROS): accuracy, time to first correct
label, flips, untagged persons named. Usage: python bench/bench_ble_fusion.py [--seeds N]
[--tags 2] (tags per worker: 2 = one in each front pocket).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from ros_cw_safety.fusion import synthetic as syn


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument('--seeds', type=int, default=6)
    p.add_argument('--duration-s', type=float, default=120.0)
    p.add_argument('--tags', type=int, default=1, choices=(1, 2), help='tags per worker')
    args = p.parse_args()
    for swing in (False, True):
        acc, cov, ttfc, flips, named, secs, steps = [], [], [], 0, 0.0, 0.0, 0
        for seed in range(args.seeds):
            sc = syn.site(n_tagged=4, n_untagged=1, duration_s=args.duration_s, seed=seed,
                          swing=swing, tags=args.tags)
            t0 = time.perf_counter()
            tr = syn.run(sc, seed=seed)
            secs += time.perf_counter() - t0
            steps += len(tr.t_s)
            s = syn.score(sc, tr)
            acc.append(s.accuracy)
            cov.append(s.coverage)
            ttfc += s.time_to_first_correct_s
            flips += s.flips
            named += s.untagged_named_s
        print(f'{"swing" if swing else "fixed"}: seeds={args.seeds} accuracy={np.nanmean(acc):.3f}'
              f' (min {np.nanmin(acc):.3f}) coverage={np.nanmean(cov):.3f} '
              f'ttfc_median={np.median(ttfc):.1f}s ttfc_n={len(ttfc)}/{4 * args.seeds} '
              f'flips={flips} untagged_named_s={named:.1f} '
              f'update_ms={1e3 * secs / steps:.2f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
