"""
Identity fusion on the simulator's beacon streams with truth tracks (no ROS).

For each scenario the simulator gives, per revolution, the workers' true positions and whether
the LiDAR sees them (``visible``, from casting every ``--vis-every`` revolutions), the receiver
antenna's position, and its iBeacon advertisements. Tracks are the visible workers (id kept
through occlusions up to ``--coast-s`` like the tracker's occlusion hold, at the last seen
position; a new id after longer gaps), with centroid noise; the advertisements go through the
scanner's own :class:`SightingProcessor` (iBeacon parsing, registry, TxPower) into
:class:`IdentityFusion`, exactly as the nodes chain them. Scored like the scorecard
(``evaluation.scorecard.score_identity``): per worker from its first tracked revolution,
accuracy after 15 s of co-observation of each (worker, track) pair (correct share of tracked
time; ``precision``: of MATCHED time; also from 15 s after the worker was first tracked), time to
first correct label (never correct: its whole tracked time), label flips, and the seconds an
untagged person carried a worker's name.

Usage: python bench/bench_fusion_sim.py [--scenarios fixed_site backhoe_swing crowded]
[--seeds 0 1] (seed None = the scenario's own). Visibility casting is slow (~0.13 s per
revolution), so the revolutions are cached in $TMPDIR/cw_fusion_sim, keyed by the scenario file
and the simulator's code (``--no-cache`` to recompute); the advertisements are made afresh.
The worker registry is config/workers.yaml (two tags per worker, as in the companion paper);
``--tags-per-worker 1`` keeps each worker's first tag only (the same paths, the first tag's
advertisements unchanged), ``--interval-s 0.5`` makes the tags advertise at another interval.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from ros_cw_safety import contract
from ros_cw_safety.ble.ranging import RangingConfig
from ros_cw_safety.ble.registry import WorkerRegistry
from ros_cw_safety.ble.sightings import SightingProcessor
from ros_cw_safety.evaluation.scorecard import IdentityTally
from ros_cw_safety.fusion.identity import FusionConfig, IdentityFusion, TrackObs
from ros_cw_safety.rosenv import config_dir
from ros_cw_safety.sim import Simulator, load_scenario

sys.path.insert(0, str(Path(__file__).parent))
from sim_revolutions import cache_key  # noqa: E402

T0_NS = 1_700_000_000 * 10**9


def registry_path(tags_per_worker: int | None) -> Path:
    """The shipped registry, or a copy keeping each worker's first ``tags_per_worker`` tags."""
    shipped = config_dir() / 'workers.yaml'
    if tags_per_worker is None:
        return shipped
    data = yaml.safe_load(shipped.read_text())
    for w in data['workers']:
        tags = w.pop('beacons', None) or [w.pop('beacon')]
        w['beacons'] = tags[:tags_per_worker]
    out = Path(tempfile.gettempdir()) / 'cw_fusion_sim' / f'workers_{tags_per_worker}tag.yaml'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(data))
    return out


def streams(name: str, seed: int | None, vis_every: int, cache: bool,
            interval_s: float | None = None, registry: Path | None = None) -> dict:
    """Per-revolution worker truth + receiver position, and the advertisements."""
    scn = load_scenario(name)
    if interval_s is not None:  # what-if: another advertising interval, paths unchanged
        scn = dataclasses.replace(scn, beacons=dataclasses.replace(scn.beacons,
                                                                   interval_s=interval_s))
    sim = Simulator(scn, seed=seed, t0_ns=T0_NS, registry=registry)
    # keyed by the scenario file and the simulator's code too (sim_revolutions.cache_key): a
    # changed simulator or scenario must not serve old revolutions
    path = (Path(tempfile.gettempdir()) / 'cw_fusion_sim'
            / f'{cache_key(name, seed)}_{seed}_{vis_every}_revs.pkl')
    revs = pickle.loads(path.read_bytes()) if cache and path.exists() else None
    if revs is None:
        revs = _revolutions(sim, vis_every)
        if cache:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(pickle.dumps(revs))
    return {'revs': revs, 'adverts': sim.advertisements(0.0, sim.n_revolutions()
                                                        * sim.revolution_s)}


def _revolutions(sim: Simulator, vis_every: int) -> list:
    n = sim.n_revolutions()
    revs = []
    visible: dict[str, bool] = {}
    for k in range(n):
        if k % vis_every == 0:
            rec = sim.revolution_index(k).truth
            visible = {o['object_id']: o['visible'] for o in rec['objects']
                       if o['class'] == 'worker'}
        else:
            rec = sim.scene_truth(k)
        t_s = (rec['stamp_ns'] - T0_NS) / 1e9
        rx = sim._receiver_at(t_s)
        revs.append((rec['stamp_ns'], (float(rx[0]), float(rx[1])),
                     [(o['object_id'], o['worker_id'], o['beacon'], o['x_m'], o['y_m'],
                       visible.get(o['object_id'], False))
                      for o in rec['objects'] if o['class'] == 'worker']))
    return revs


def run(data: dict, cfg: FusionConfig, coast_s: float, track_sigma_m: float,
        seed: int, registry_file: Path | None = None) -> dict:
    """Drive fusion through one stream; scorecard-like numbers."""
    rng = np.random.default_rng(seed)
    registry = WorkerRegistry.load(registry_file or config_dir() / 'workers.yaml')
    scanner = SightingProcessor(registry, RangingConfig())
    fusion = IdentityFusion(cfg, registry)
    adverts = data['adverts']
    k = 0
    next_id = 1
    track_of: dict[str, int] = {}
    last_seen: dict[str, tuple[int, float, float]] = {}
    tally = IdentityTally(15.0, 0.1)  # the scorecard's own counting
    secs = 0.0
    for stamp, antenna, workers in data['revs']:
        while k < len(adverts) and adverts[k]['stamp_ns'] <= stamp:
            a = adverts[k]
            md = {int(c): bytes.fromhex(h) for c, h in a['manufacturer_data'].items()}
            s = scanner.process(a['stamp_ns'], a['address'], a['rssi'], md)
            if s is not None:
                fusion.add_sighting(s.beacon, s.stamp_ns, s.rssi_dbm, s.tx_power_dbm,
                                    s.distance_m)
            k += 1
        tracks, who = [], {}
        for oid, _wid, _b, x, y, vis in workers:
            if vis:
                if oid not in track_of:
                    track_of[oid] = next_id
                    next_id += 1
                last_seen[oid] = (stamp, x, y)
            elif oid in track_of and (stamp - last_seen[oid][0]) * 1e-9 > coast_s:
                del track_of[oid]  # the tracker dropped it; a new id when seen again
            if oid in track_of:
                _, lx, ly = last_seen[oid]
                tid = track_of[oid]
                tracks.append(TrackObs(tid, lx + rng.normal(0, track_sigma_m),
                                       ly + rng.normal(0, track_sigma_m), 'worker'))
                who[tid] = oid
        t0 = time.thread_time()
        res = fusion.update(tracks, stamp, antenna)
        secs += time.thread_time() - t0
        truth = {oid: (wid, b) for oid, wid, b, *_ in workers}
        for tid, oid in who.items():
            ident = res.tracks[tid]
            carried = (ident.worker.worker_id if ident.status == contract.IDENTITY_MATCHED
                       and ident.worker else '')
            wid, beacon = truth[oid]
            tally.add(stamp, oid, tid, carried, wid if beacon else '')
    t = tally
    return {'accuracy': t.ok / t.n if t.n else float('nan'),
            'accuracy_after_first_seen': t.ok_seen / t.n_seen if t.n_seen else float('nan'),
            'precision': t.matched_ok / t.matched if t.matched else float('nan'),
            'ttfc': t.time_to_first_correct_s(), 'flips': t.flips,
            'untagged_named_s': t.untagged_labelled_s,
            'wrong_s': {f'{w}->{c}': round(v, 1) for (w, c), v in t.wrong_s.items()},
            'never': t.never_correct(),
            'update_ms': 1e3 * secs / max(1, len(data['revs']))}  # thread CPU: load-proof


def _parse(default: object, text: str) -> object:
    """A --set value of the type of the field's default (bool('False') would be True)."""
    if isinstance(default, bool):
        if text.lower() not in ('true', 'false', '1', '0'):
            raise SystemExit(f'not a bool: {text}')
        return text.lower() in ('true', '1')
    return type(default)(text)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument('--scenarios', nargs='+', default=['fixed_site', 'backhoe_swing', 'crowded'])
    p.add_argument('--seeds', nargs='+', default=['none'],
                   help="simulator seeds ('none': the scenario's own)")
    p.add_argument('--vis-every', type=int, default=5, help='cast visibility every N revs')
    p.add_argument('--interval-s', type=float, default=None,
                   help="what-if advertising interval (scenario's own: 1.0 s)")
    p.add_argument('--tags-per-worker', type=int, default=None,
                   help="keep each worker's first N tags of config/workers.yaml (default: all)")
    p.add_argument('--coast-s', type=float, default=3.0,
                   help="occlusion hold of the tracks (the tracker's occlusion_hold_s)")
    p.add_argument('--track-sigma-m', type=float, default=0.05)
    p.add_argument('--no-cache', action='store_true')
    p.add_argument('--set', action='append', default=[], metavar='FIELD=VALUE',
                   help='FusionConfig override, e.g. --set match_llr=5')
    p.add_argument('--verbose', action='store_true', help='per-worker times to first correct')
    args = p.parse_args()
    cfg = FusionConfig(**{k: _parse(getattr(FusionConfig(), k), v) for k, v in (
        kv.split('=', 1) for kv in args.set)})
    reg = registry_path(args.tags_per_worker)
    for name in args.scenarios:
        accs, seen, precs, ttfcs, flips, named, never, ms = [], [], [], [], 0, 0.0, [], []
        for sd in args.seeds:
            seed = None if sd == 'none' else int(sd)
            data = streams(name, seed, args.vis_every, not args.no_cache, args.interval_s, reg)
            r = run(data, cfg, args.coast_s, args.track_sigma_m, seed or 0, reg)
            accs.append(r['accuracy'])
            seen.append(r['accuracy_after_first_seen'])
            precs.append(r['precision'])
            ttfcs += list(r['ttfc'].values())
            flips += r['flips']
            named += r['untagged_named_s']
            never += r['never']
            ms.append(r['update_ms'])
            if args.verbose:
                print(f'  {name} seed={sd}: acc={r["accuracy"]:.3f} prec={r["precision"]:.3f} '
                      + ' '.join(
                    f'{w}={v:.1f}' for w, v in sorted(r['ttfc'].items()))
                      + f' wrong_s={r["wrong_s"]}')
        print(f'{name}: seeds={len(args.seeds)} accuracy={np.nanmean(accs):.3f} '
              f'(min {np.nanmin(accs):.3f}; after first seen {np.nanmean(seen):.3f}) '
              f'precision={np.nanmean(precs):.3f} '
              f'ttfc_median={np.median(ttfcs):.1f}s flips={flips} '
              f'untagged_named_s={named:.1f} never_correct={never} '
              f'update_ms={np.mean(ms):.2f}', flush=True)
    return 0


if __name__ == '__main__':
    os.environ.setdefault('PYTHONHASHSEED', '0')
    raise SystemExit(main())
