"""
Are two versions of the extraction bit-identical? Dump one's outputs, compare the other's.

A speed change to the extraction must not change a single output. This runs the extraction
over the benchmark's revolutions (bench_extraction: the analytic site, single and dual return,
the real pcap and bag recordings) and ``--sim`` revolutions each of fixed_site and
backhoe_swing (as the extraction sim test configures them: fixed scanner; odometry-aligned
static map with the truth pose), and keeps per revolution the labels, cluster ids, candidate
table, ground flags, heights, cell ground and plane. ``compare`` reruns and reports every
array that differs (exactly: bits, shapes and dtypes).

    git archive REF ros_cw_safety config | tar -x -C /tmp/ref
    .venv/bin/python bench/extraction_identical.py dump /tmp/ref.pkl --package-root /tmp/ref
    .venv/bin/python bench/extraction_identical.py compare /tmp/ref.pkl

The simulated revolutions come from bench/sim_revolutions' cache, keyed by the simulator's
code: a reference dumped with another simulator is refused (its input was different).
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
from pathlib import Path

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

REPO = Path(__file__).resolve().parent.parent
_KEYS = ('label', 'cluster_id', 'candidates', 'is_ground', 'noise', 'vertical', 'height_m',
         'above_ground_m', 'cell_ground_m', 'normal', 'd')


def _revolution_sets(shared_data: Path, n_sim: int):
    """(name, [(points, sensor_pose or None, stamp_ns)], config, input key) per set."""
    import bench_extraction as be
    import numpy as np
    from extraction_real import bag_revolutions, pcap_revolutions
    from extraction_scenes import revolution
    from extraction_sim import _pose_matrix, scenario_config
    from ros_cw_safety.extraction import ExtractionConfig
    from ros_cw_safety.extraction.config import GroundConfig
    from sim_revolutions import cache_key, load_revolutions

    def stamped(revs: list, repeat: int) -> list:
        return [(p, None, i * 100_000_000) for i, p in enumerate(revs * repeat)]

    scene = be._full_scene()
    yield ('site single', stamped([revolution(scene, seed=i, dropout=0.0)[0]
                                   for i in range(3)], 2), ExtractionConfig(), '')
    yield ('site dual', stamped([revolution(scene, seed=i, dropout=0.0, dual=True)[0]
                                 for i in range(3)], 2), ExtractionConfig(), '')
    yield ('pcap', stamped([p for p, _ in pcap_revolutions(shared_data)], 3),
           ExtractionConfig(ground=GroundConfig(sensor_height_m=1.8)), '')
    yield ('bag', stamped([p for p, _ in bag_revolutions(shared_data)], 2),
           ExtractionConfig(ground=GroundConfig(sensor_height_m=0.72, prior_band_m=0.3)), '')
    for name in ('fixed_site', 'backhoe_swing'):
        if n_sim <= 0:
            break
        cfg = scenario_config(name)
        odom0 = None
        items = []
        for r in load_revolutions(name, seed=0, n=n_sim):
            pose = _pose_matrix(r.truth['sensor_pose'])
            if odom0 is None:
                odom0 = np.linalg.inv(pose)
            items.append((r.points, odom0 @ pose if cfg.background.mode == 'odometry' else None,
                          r.stamp_ns))
        yield name, items, cfg, cache_key(name)


def run(shared_data: Path, n_sim: int) -> dict:
    """Outputs per set: {'input': key, 'revolutions': [dict of arrays per revolution]}."""
    from ros_cw_safety.extraction import Extractor

    out = {}
    for name, items, cfg, key in _revolution_sets(shared_data, n_sim):
        ex = Extractor(cfg)
        revs = []
        for points, pose, stamp in items:
            r = ex.process(points, stamp, pose)
            g = r.ground
            revs.append(dict(label=r.label, cluster_id=r.cluster_id, candidates=r.candidates,
                             is_ground=g.is_ground, noise=g.noise, vertical=g.vertical,
                             height_m=g.height_m, above_ground_m=g.above_ground_m,
                             cell_ground_m=g.cell_ground_m, normal=g.plane.normal,
                             d=g.plane.d))
        out[name] = {'input': key, 'revolutions': revs}
        print(f'{name}: {len(revs)} revolutions', flush=True)
    return out


def _same(a, b) -> bool:
    import numpy as np

    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.names:
        return all(_same(a[f], b[f]) for f in a.dtype.names)
    # Bits, not values: NaN equals NaN, -0.0 differs from 0.0.
    return a.tobytes() == b.tobytes()


def _how_far(a, b) -> str:
    """How two arrays of one shape differ: elements and largest absolute difference."""
    import numpy as np

    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return f'shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}'
    if a.dtype.names:
        return 'fields ' + ', '.join(f for f in a.dtype.names if not _same(a[f], b[f]))
    differ = a.view(np.uint8).reshape(a.shape + (-1,)) != b.view(np.uint8).reshape(
        b.shape + (-1,)) if a.ndim else np.array([True])
    n = int(np.count_nonzero(differ.reshape(a.size, -1).any(axis=1))) if a.size else 0
    out = f'{n} of {a.size} elements'
    if a.dtype.kind in 'fiu' and a.size:
        d = np.abs(a.astype(np.float64) - b.astype(np.float64))
        out += f', largest difference {float(np.nanmax(d)) if np.any(~np.isnan(d)) else 0.0:.3g}'
    return out


def compare(ref: dict, new: dict) -> int:
    """Print each differing array; return the number of differences (-1: other input)."""
    bad = 0
    for name, r in ref.items():
        if name not in new:
            print(f'{name}: not run now')
            bad += 1
            continue
        n = new[name]
        if r['input'] != n['input']:
            print(f'{name}: simulated input differs ({r["input"]} vs {n["input"]}): not compared')
            return -1
        if len(r['revolutions']) != len(n['revolutions']):
            print(f'{name}: {len(r["revolutions"])} vs {len(n["revolutions"])} revolutions')
            bad += 1
        for i, (a, b) in enumerate(zip(r['revolutions'], n['revolutions'], strict=False)):
            for k in _KEYS:
                if not _same(a[k], b[k]):
                    bad += 1
                    if bad <= 40:
                        print(f'DIFF {name} revolution {i}: {k} ({_how_far(a[k], b[k])})')
    print(f'differences: {bad}')
    return bad


def main(argv: list[str] | None = None) -> int:
    """dump PATH | compare PATH."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('mode', choices=('dump', 'compare'))
    ap.add_argument('path', type=Path)
    ap.add_argument('--sim', type=int, default=150,
                    help='revolutions each of fixed_site and backhoe_swing (0: none)')
    ap.add_argument('--package-root', type=Path, default=None,
                    help='import ros_cw_safety from here (a reference version) instead')
    ap.add_argument('--shared-data', type=Path, default=REPO.parent / 'shared' / 'data')
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO / 'bench'))
    sys.path.insert(0, str(REPO / 'test' / 'extraction'))
    if args.package_root is not None:
        sys.path.insert(0, str(args.package_root.resolve()))
    import ros_cw_safety

    print(f'ros_cw_safety from {Path(ros_cw_safety.__file__).parent}')
    out = run(args.shared_data, args.sim)
    if args.mode == 'dump':
        args.path.write_bytes(pickle.dumps(out))
        return 0
    return 0 if compare(pickle.loads(args.path.read_bytes()), out) == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
