"""
Benchmark: ms per revolution of the whole extraction, with Patchwork++ timed on the same data.

Revolutions: the real outdoor pcap (strongest return) and indoor bag (dual return), and
analytic full-FOV site scenes (single ~29k and dual ~57k points: ground + walls ring + workers,
every laser returns). Reports the median and 90th percentile of each stage (thread CPU time by
default: the pipeline's stage clock is swapped for ``time.thread_time`` in this process;
``--clock wall`` for wall-clock stages) and of Patchwork++'s ``estimateGround`` (wall clock) on
the same revolutions, in the same run, on one core, and the thread CPU time of the whole
extraction, of Patchwork++ and of our range image + ground alone, with their ratios: the median
of the per-revolution ratios, each revolution's pair timed back to back (wall-clock times swing
with the load of a shared machine; CPU-time ratios within one run much less).

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_extraction.py

``--warm-s 10`` times a running node instead (the static map has learned the scene, so the
static-versus-moving test and split_people have their work to do). ``--set ground.sectors=90``
(repeatable) times every set with that config field overridden, without editing config.py.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import os
import sys
import time
from pathlib import Path

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'test' / 'extraction'))

from extraction_real import bag_revolutions, pcap_revolutions  # noqa: E402
from extraction_scenes import Box, Scene, revolution, worker  # noqa: E402
from ros_cw_safety.extraction import STAGES, ExtractionConfig, Extractor  # noqa: E402
from ros_cw_safety.extraction.config import GroundConfig  # noqa: E402
from ros_cw_safety.extraction.ground import GroundEstimator  # noqa: E402
from ros_cw_safety.extraction.range_image import project  # noqa: E402


def _full_scene() -> Scene:
    # Walls all round at 35-45 m so the upward lasers return too (a full single revolution).
    walls = [Box(40, 0, 1, 90, 12, kind='wall'), Box(-40, 0, 1, 90, 12, kind='wall'),
             Box(0, 40, 90, 1, 12, kind='wall'), Box(0, -40, 90, 1, 12, kind='wall')]
    people = [worker(4 + i * 1.5, (-1) ** i * (2 + i), yaw=0.3 * i) for i in range(8)]
    return Scene(sensor_height_m=2.0, boxes=people + walls
                 + [Box(15, 10, 2.5, 6.5, 3.0, 0.4, kind='truck')],
                 ramp=(18, 30, -20, 0, 10.0))


def _patchwork(sensor_height_m: float):
    import pypatchworkpp

    par = pypatchworkpp.Parameters()
    par.sensor_height = float(sensor_height_m)
    par.verbose = False
    return pypatchworkpp.patchworkpp(par)


def bench(name: str, revs: list[np.ndarray], cfg: ExtractionConfig, repeats: int,
          warm_s: float = 0.0) -> dict:
    """Time the extraction and Patchwork++ on the same revolutions (10 Hz stamps)."""
    ex = Extractor(cfg)
    pw = _patchwork(cfg.ground.sensor_height_m)
    # The ground alone (range image + plane + local ground), as Patchwork++ is timed: a second
    # estimator on the same revolutions, CPU time.
    gnd = GroundEstimator(cfg.ground)
    rcfg = cfg.range_image
    ground_cpu_ms = []
    # Warm-up: first-call allocations and the plane prior; with warm_s, that many seconds of
    # revolutions first, so that the static map has learned the scene (as in a running node
    # after background.static_after_s; before it, nothing is static and split_people idles).
    n_warm = max(2, int(round(warm_s * 10.0)))
    for k in range(n_warm):
        ex.process(revs[k % len(revs)], k * 100_000_000)
    stages = {k: [] for k in STAGES}
    pw_ms, cpu_ms, pw_cpu_ms = [], [], []
    for rep in range(repeats):
        for i, pts in enumerate(revs):
            c0 = time.thread_time()
            res = ex.process(pts, (n_warm + rep * len(revs) + i) * 100_000_000)
            cpu_ms.append((time.thread_time() - c0) * 1e3)
            for k in STAGES:
                stages[k].append(res.timings_ms[k])
            cloud = np.stack([pts['x'], pts['y'], pts['z'], pts['intensity']],
                             axis=1).astype(np.float64)
            t0, c0 = time.perf_counter(), time.thread_time()
            pw.estimateGround(cloud)
            pw_ms.append((time.perf_counter() - t0) * 1e3)
            pw_cpu_ms.append((time.thread_time() - c0) * 1e3)
            c0 = time.thread_time()
            # As the extractor does: contiguous coordinate columns, passed as an (N, 3) view.
            xyz = np.stack([pts['x'], pts['y'], pts['z']]).T
            gnd.estimate(xyz, project(xyz, pts['intensity'], pts['ring'],
                                      azimuth_resolution_deg=rcfg.azimuth_resolution_deg,
                                      min_range_m=rcfg.min_range_m,
                                      max_range_m=rcfg.max_range_m))
            ground_cpu_ms.append((time.thread_time() - c0) * 1e3)
    n = int(np.median([p.shape[0] for p in revs]))
    row = {'name': name, 'points': n}
    # Per revolution, so that a burst of load on the shared machine falls in both.
    row['ground_ratio'] = float(np.median(np.array(ground_cpu_ms) / np.array(pw_cpu_ms)))
    row['whole_ratio'] = float(np.median(np.array(cpu_ms) / np.array(pw_cpu_ms)))
    for k, v in stages.items():
        row[k] = (float(np.median(v)), float(np.percentile(v, 90)))
    row['patchwork'] = (float(np.median(pw_ms)), float(np.percentile(pw_ms, 90)))
    # CPU time of this thread: what one core spends, less inflated by a loaded machine
    # than the wall-clock stages (min: the least disturbed run).
    row['cpu'] = (float(np.median(cpu_ms)), float(np.min(cpu_ms)))
    row['patchwork_cpu'] = (float(np.median(pw_cpu_ms)), float(np.min(pw_cpu_ms)))
    row['ground_cpu'] = (float(np.median(ground_cpu_ms)), float(np.min(ground_cpu_ms)))
    return row


def overridden(cfg: ExtractionConfig, settings: list[str]) -> ExtractionConfig:
    """``cfg`` with ``SECTION.FIELD=VALUE`` settings applied (values as Python literals)."""
    for item in settings:
        key, sep, text = item.partition('=')
        section, dot, name = key.strip().partition('.')
        if not sep or not dot or not hasattr(cfg, section) \
                or name not in {f.name for f in dataclasses.fields(getattr(cfg, section))}:
            raise SystemExit(f'--set {item!r}: expected SECTION.FIELD=VALUE of ExtractionConfig')
        try:
            value = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError):
            value = text.strip()
        part = dataclasses.replace(getattr(cfg, section), **{name: value})
        cfg = dataclasses.replace(cfg, **{section: part})
    return cfg


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--repeats', type=int, default=10)
    ap.add_argument('--shared-data', type=Path, default=REPO.parent / 'shared' / 'data')
    ap.add_argument('--warm-s', type=float, default=0.0,
                    help='seconds of revolutions (10 Hz) before timing: a learned static map')
    ap.add_argument('--clock', choices=('cpu', 'wall'), default='cpu',
                    help='the stage columns: thread CPU time (default) or wall clock')
    ap.add_argument('--set', action='append', default=[], metavar='SECTION.FIELD=VALUE',
                    help='override a config field in every set, e.g. ground.sectors=90')
    args = ap.parse_args(argv)
    if args.clock == 'cpu':
        import types

        from ros_cw_safety.extraction import pipeline

        pipeline.time = types.SimpleNamespace(perf_counter=time.thread_time)
    la = os.getloadavg()
    print(f'load average at start (1, 5, 15 min): {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}')
    scene = _full_scene()
    single = [revolution(scene, seed=i, dropout=0.0)[0] for i in range(3)]
    dual = [revolution(scene, seed=i, dropout=0.0, dual=True)[0] for i in range(3)]
    w = args.warm_s

    def cfg_of(cfg: ExtractionConfig) -> ExtractionConfig:
        return overridden(cfg, args.set)

    rows = [
        bench('site single-return (analytic)', single, cfg_of(ExtractionConfig()), args.repeats,
              w),
        bench('site dual-return (analytic)', dual, cfg_of(ExtractionConfig()), args.repeats, w),
        bench('real pcap strongest (outdoor)',
              [p for p, _ in pcap_revolutions(args.shared_data)],
              cfg_of(ExtractionConfig(ground=GroundConfig(sensor_height_m=1.8))),
              args.repeats * 3, w),
        bench('real bag dual (indoor)', [p for p, _ in bag_revolutions(args.shared_data)],
              cfg_of(ExtractionConfig(ground=GroundConfig(sensor_height_m=0.72,
                                                          prior_band_m=0.3))),
              args.repeats, w),
    ]
    if w > 0.0:
        print(f'after {w:g} s of revolutions (static map learned)')
    if args.set:
        print('config overridden: ' + ', '.join(args.set))
    cols = ['range_image', 'ground', 'clustering', 'classify', 'background', 'total',
            'patchwork', 'cpu', 'patchwork_cpu', 'ground_cpu']
    print(f'{"revolutions":34s} {"points":>7s} ' + ' '.join(f'{c:>16s}' for c in cols))
    for r in rows:
        cells = ' '.join(f'{r[c][0]:7.2f} / {r[c][1]:6.2f}' for c in cols)
        print(f'{r["name"]:34s} {r["points"]:7d} {cells}')
    clock = 'thread CPU time' if args.clock == 'cpu' else 'wall clock'
    print(f'ms per revolution: stages median / p90 ({clock}); patchwork = pypatchworkpp '
          'estimateGround, median / p90 (wall clock); cpu, patchwork_cpu: thread CPU time of '
          'the whole extraction and of Patchwork++, median / min; ground_cpu: thread CPU time '
          'of range image + ground alone, median / min')
    # Ratios within one run are what a shared, loaded machine still measures fairly.
    for r in rows:
        print(f'{r["name"]:34s} ground / Patchwork++ {r["ground_ratio"]:.2f} '
              f'(cpu, median of per-revolution ratios); '
              f'whole extraction / Patchwork++ {r["whole_ratio"]:.2f}')
    la = os.getloadavg()
    print(f'load average (1, 5, 15 min): {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
