"""
Oracle upper bound of identity fusion on the simulator's scenarios (no ROS).

What could *any* fusion reach with these sightings? The oracle knows what no fusion can: the
simulator's own truth (every person's position and heading at every advertisement, the
receiver antenna's position) and its exact RSSI model (``sim.beacons``: path loss n, Gaussian
shadowing sigma, body loss from the heading, the tag's TxPower, no tag bias). At each revolution
it scores the whole history of sightings so far: the log-likelihood of every (beacon, person)
pair, then the joint exclusive assignment of beacons to people (Hungarian; an untagged visitor
is a person a beacon could be assigned to). A person's track carries the beacon's worker when
the max-marginal margin (best joint assignment with the pair minus best without it, nats)
reaches ``--llr`` — the confidence rule that keeps precision 1.0 and the visitor unnamed.

Variants (``--variants``):

``exact``     all-seeing, heading known: the body loss of each sighting is known.
``marg``      all-seeing, body loss marginalised (blocking uniform on 0..1, each sighting on its
              own). Mis-specified on purpose: a worker facing away stays facing away, and
              treating the loss as independent per sighting names the wrong worker confidently
              (backhoe_swing: precision 0) -- body loss has to follow the heading.
``tracked_level``  as ``tracked``, but a beacon 'not in view' keeps one constant level
              (N(-24, 7 dB), integrated out), as a standing unseen worker does: the
              alternative the fusion's own 'not tracked' hypothesis is.
``tracked_bias``  as ``tracked`` with an unknown per-tag offset (N(0, ``--bias-sigma-db``),
              integrated out): what the fusion's calibration-error prior costs.
``tracked``   what a LiDAR can know: a person's position only while tracked (the bench's tracks:
              visible, held up to ``--coast-s``), heading from truth; a sighting while the
              hypothesised person is untracked, or for a beacon 'not in view', scores a broad
              level density (RSSI - TxPower ~ N(-24, 8 dB), anywhere on the site).

Channel overrides (the simulator itself unchanged): ``--interval-s`` (advertising interval,
scenario default 1.0 s) and ``--antennas 2`` (a second receiver on the counterweight, upper
structure (-2.5, 0, 2.2); its sightings from a simulator with another seed, i.e. independent
shadowing and losses, same worker paths).

Scored as ``bench_fusion_sim`` (same tracks, same visibility cache): accuracy after 15 s of
co-observation of each (worker, track) pair, precision, median time to first correct label,
seconds a visitor carried a name.

Usage: python bench/bench_fusion_bound.py [--scenarios fixed_site backhoe_swing]
[--seeds none 11 12] [--variants exact tracked tracked_level tracked_bias marg] [--llr 4.6]
[--interval-s 1.0] [--antennas 1] [--tags-per-worker 1]  (default: every tag of
config/workers.yaml, two per worker)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
from ros_cw_safety.evaluation.scorecard import IdentityTally
from ros_cw_safety.sim import Simulator, load_scenario
from ros_cw_safety.sim import beacons as B
from scipy.optimize import linear_sum_assignment

sys.path.insert(0, str(Path(__file__).parent))
from bench_fusion_sim import T0_NS, registry_path, streams  # noqa: E402

_NEG = -1e9
FREE_MU_DB, FREE_SIGMA_DB = -24.0, 8.0
LEVEL_SIGMA_DB = 7.0
U_GRID = np.linspace(0.0, 1.0, 9)


def sightings(name: str, seed: int | None, interval_s: float, antennas: int,
              registry: Path | None = None) -> list[tuple]:
    """
    (t_s, worker_id, rssi - tx, per-person (mean without body loss, blocking) or None).

    Every tag a worker carries (the registry's) is a sighting of that worker; the oracle's
    per-person channel puts the tag in its own pocket of each hypothesised person.
    """
    scn = load_scenario(name)
    scn = dataclasses.replace(scn, beacons=dataclasses.replace(scn.beacons, interval_s=interval_s))
    receivers = [(None, scn)]
    if antennas == 2:
        receivers.append((1, dataclasses.replace(scn, beacons=dataclasses.replace(
            scn.beacons, receiver=(-2.5, 0.0, 2.2)))))
    out = []
    for k, s in receivers:
        sd = (scn.seed if seed is None else seed) + (0 if k is None else 1000 * k)
        sim = Simulator(s, seed=sd, t0_ns=T0_NS, registry=registry)
        addr = {tag.address: tag for tags in sim.worker_tags.values() for tag in tags}
        for a in sim.advertisements(0.0, sim.n_revolutions() * sim.revolution_s):
            t = (a['stamp_ns'] - T0_NS) * 1e-9
            rx = sim._receiver_at(t)
            tag = addr[a['address']]
            per = []
            for wm in sim.scene.workers:
                present, xy, heading, posture, _ = wm.at(t)
                if not present:
                    per.append(None)
                    continue
                txy = B.pocket_xy(xy, heading, tag.pocket)
                z = float(s.terrain_height(xy[0], xy[1]))
                pocket = np.array([txy[0], txy[1], z + (0.6 if posture in (
                    'crouching', 'sitting') else 1.15 * wm.spec.height_m / 1.75)])
                d = max(float(np.linalg.norm(pocket - rx)), 0.1)
                per.append((-10.0 * s.beacons.path_loss_exponent * math.log10(d),
                            B.blocking(B.tag_facing(heading, tag.pocket), pocket[:2], rx[:2])))
            out.append((t, tag.worker_id, a['rssi'] - a['tx_power'], per))
    out.sort(key=lambda x: x[0])
    return out, scn.beacons


def log_norm(x: np.ndarray, s: float) -> np.ndarray:
    return -0.5 * (x / s) ** 2 - math.log(s * math.sqrt(2 * math.pi))


def run(data: dict, sights: list, spec, variant: str, llr: float, coast_s: float,
        bias_sigma_db: float = 3.0) -> dict:
    """Oracle labels through one stream, scored like bench_fusion_sim."""
    revs = data['revs']
    oids = [o[0] for o in revs[0][2]]
    tagged = {o[0]: o[1] for o in revs[-1][2] if o[1]}
    beacons = sorted(set(tagged.values()))
    bi = {w: i for i, w in enumerate(beacons)}
    P = len(oids)
    sig = spec.shadowing_db
    ll = np.zeros((len(beacons), P))  # log-likelihood of beacon i being person p
    # tracked_bias: sufficient statistics of the residuals (n, sum, sum of squares) per pair
    stats = np.zeros((3, len(beacons), P))
    fstats = np.zeros((3, len(beacons)))  # tracked_level: the same of RSSI - TxPower - FREE_MU
    free = np.zeros(len(beacons))  # ... of beacon i being nobody tracked
    heard = np.zeros(len(beacons), bool)
    track_of: dict[str, int] = {}
    last_seen: dict[str, int] = {}
    next_id = 1
    tracked: set[str] = set()
    k = 0
    tally = IdentityTally(15.0, 0.1)  # the scorecard's own counting
    for stamp, _antenna, workers in revs:
        t_rev = (stamp - T0_NS) * 1e-9
        # tracks as bench_fusion_sim makes them (the tracked set before this revolution's
        # sightings is the one the oracle's 'tracked' variant may use for them)
        while k < len(sights) and sights[k][0] <= t_rev:
            t, wid, r, per = sights[k]
            i = bi[wid]
            heard[i] = True
            f = float(log_norm(np.array(r - FREE_MU_DB), math.hypot(FREE_SIGMA_DB, sig)))
            free[i] += f
            fstats[:, i] += (1.0, r - FREE_MU_DB, (r - FREE_MU_DB) ** 2)
            for p, c in enumerate(per):
                if c is None:
                    ll[i, p] += _NEG
                    continue
                mu0, blk = c
                if variant == 'marg':
                    v = float(np.log(np.mean(np.exp(log_norm(
                        r - (mu0 - spec.body_loss_db * U_GRID), sig)))))
                else:
                    v = float(log_norm(np.array(r - mu0 + spec.body_loss_db * blk), sig))
                if variant.startswith('tracked') and oids[p] not in tracked:
                    v = f
                elif variant == 'tracked_bias':
                    e = r - mu0 + spec.body_loss_db * blk
                    stats[:, i, p] += (1.0, e, e * e)
                    v = f  # replaced below by the bias-marginal likelihood of the residuals
                    ll[i, p] -= f
                ll[i, p] += v
            k += 1
        for oid, _w, _b, _x, _y, vis in workers:
            if vis:
                if oid not in track_of:
                    track_of[oid] = next_id
                    next_id += 1
                last_seen[oid] = stamp
            elif oid in track_of and (stamp - last_seen[oid]) * 1e-9 > coast_s:
                del track_of[oid]
        tracked = set(track_of)
        score = ll
        if variant == 'tracked_bias':
            nn, s1, s2 = stats
            s2b, sb2 = sig * sig, bias_sigma_db * bias_sigma_db
            score = ll + (-0.5 * (s2 / s2b - (s1 / s2b) ** 2 / (nn / s2b + 1.0 / sb2))
                          - 0.5 * np.log1p(nn * sb2 / s2b)
                          - nn * math.log(sig * math.sqrt(2 * math.pi)))
        fr = free
        if variant == 'tracked_level':
            nn, s1, s2 = fstats
            s2b, sl2 = sig * sig, LEVEL_SIGMA_DB ** 2
            fr = (-0.5 * (s2 / s2b - (s1 / s2b) ** 2 / (nn / s2b + 1.0 / sl2))
                  - 0.5 * np.log1p(nn * sl2 / s2b) - nn * math.log(sig * math.sqrt(2 * math.pi)))
        label = assign(score, fr, heard, beacons, oids, variant, tracked, llr)
        for oid, wid, _b, *_ in workers:
            if oid not in track_of:
                continue
            tid = track_of[oid]
            tally.add(stamp, oid, tid, label.get(oid, ''), wid or '')
    t = tally
    return {'accuracy': t.ok / t.n if t.n else float('nan'),
            'precision': t.matched_ok / t.matched if t.matched else float('nan'),
            'ttfc': t.time_to_first_correct_s(), 'named': t.untagged_labelled_s}


def assign(ll: np.ndarray, free: np.ndarray, heard: np.ndarray, beacons: list[str],
           oids: list[str], variant: str, tracked: set[str], llr: float) -> dict[str, str]:
    """Person -> worker id where the max-marginal margin of the joint assignment >= llr."""
    rows = np.flatnonzero(heard)
    if rows.size == 0:
        return {}
    nb, P = rows.size, len(oids)
    # columns: people, then one 'nobody tracked' per beacon (tracked variant only)
    cost = np.full((nb, P + nb), _BIG_COST)
    cost[:, :P] = -ll[rows]
    if variant.startswith('tracked'):
        cost[np.arange(nb), P + np.arange(nb)] = -free[rows]
    r, c = linear_sum_assignment(cost)
    best = cost[r, c].sum()
    out = {}
    for i, j in zip(r, c, strict=True):
        if j >= P or oids[j] not in tracked:
            continue
        forb = cost.copy()
        forb[i, j] = _BIG_COST
        r2, c2 = linear_sum_assignment(forb)
        if forb[r2, c2].sum() - best >= llr:
            out[oids[j]] = beacons[rows[i]]
    return out


_BIG_COST = 1e12


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument('--scenarios', nargs='+', default=['fixed_site', 'backhoe_swing'])
    p.add_argument('--seeds', nargs='+', default=['none', '11', '12'])
    p.add_argument('--variants', nargs='+', default=['exact', 'tracked', 'tracked_level',
                                                         'tracked_bias'])
    p.add_argument('--llr', type=float, nargs='+', default=[4.6])
    p.add_argument('--interval-s', type=float, default=1.0)
    p.add_argument('--antennas', type=int, choices=(1, 2), default=1)
    p.add_argument('--bias-sigma-db', type=float, default=3.0)
    p.add_argument('--coast-s', type=float, default=3.0,
                   help="occlusion hold of the tracks (the tracker's occlusion_hold_s)")
    p.add_argument('--vis-every', type=int, default=5)
    p.add_argument('--tags-per-worker', type=int, default=None,
                   help="keep each worker's first N tags of config/workers.yaml (default: all)")
    p.add_argument('--verbose', action='store_true')
    a = p.parse_args()
    for name in a.scenarios:
        per_seed = []
        for sd in a.seeds:
            seed = None if sd == 'none' else int(sd)
            data = streams(name, seed, a.vis_every, True)
            per_seed.append((sd, data, *sightings(name, seed, a.interval_s, a.antennas,
                                                  registry_path(a.tags_per_worker))))
        for variant in a.variants:
            for llr in a.llr:
                accs, precs, ttfcs, named = [], [], [], 0.0
                for sd, data, sights, spec in per_seed:
                    r = run(data, sights, spec, variant, llr, a.coast_s, a.bias_sigma_db)
                    accs.append(r['accuracy'])
                    precs.append(r['precision'])
                    ttfcs += list(r['ttfc'].values())
                    named += r['named']
                    if a.verbose:
                        print(f'  {name} {variant} llr={llr} seed={sd}: acc={r["accuracy"]:.3f} '
                              f'prec={r["precision"]:.3f} ' + ' '.join(
                                  f'{w}={v:.1f}' for w, v in sorted(r['ttfc'].items())))
                print(f'{name} {variant} llr={llr} interval={a.interval_s}s '
                      f'antennas={a.antennas}: accuracy={np.nanmean(accs):.3f} '
                      f'(per seed {" ".join(f"{x:.3f}" for x in accs)}) '
                      f'precision={np.nanmin(precs):.3f}(min) '
                      f'ttfc_median={np.median(ttfcs):.1f}s untagged_named_s={named:.1f}',
                      flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
