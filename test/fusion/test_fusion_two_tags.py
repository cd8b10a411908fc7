"""A worker carrying two iBeacons (one in each front pocket, as in the companion paper)."""

from __future__ import annotations

import math

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety.fusion import synthetic as syn
from ros_cw_safety.fusion.identity import FusionConfig, IdentityFusion, TrackObs

MATCHED, STALE = contract.IDENTITY_MATCHED, contract.IDENTITY_STALE


def _slow_site(seed: int, tags: int) -> syn.Scenario:
    # tags advertising about once a second, as the shipped scenarios' (1 s, 10 % lost)
    sc = syn.site(n_tagged=4, n_untagged=1, duration_s=60.0, seed=seed, tags=tags)
    sc.noise.advert_period_s, sc.noise.loss_prob = 1.0, 0.1
    return sc


def test_workers_with_two_tags_are_named_sooner_and_longer_than_with_one() -> None:
    one, two, first_one, first_two = [], [], [], []
    for seed in (0, 1, 2):
        for tags, cov, first in ((1, one, first_one), (2, two, first_two)):
            sc = _slow_site(seed, tags)
            s = syn.score(sc, syn.run(sc, seed=seed))
            assert s.untagged_named_s == 0.0 and s.flips == 0
            assert s.accuracy == 1.0  # never a wrong name, one tag or two
            cov.append(s.coverage)
            # a worker never named correctly counts as named at the end of the run
            first += s.time_to_first_correct_s + [60.0] * (4 - len(s.time_to_first_correct_s))
    assert np.mean(two) >= np.mean(one) + 0.1, (one, two)
    assert np.median(first_two) < np.median(first_one), (first_one, first_two)


def test_a_worker_whose_one_tag_falls_silent_is_still_named_by_the_other() -> None:
    # w1 walks out and back radially; his right-pocket tag's battery dies at 20 s.
    def out_and_back(t: float) -> tuple[float, float]:
        r = 4.0 + 14.0 * abs(math.sin(math.pi * t / 40.0))
        return r, 1.0
    a = syn.Person('w1', out_and_back, 1, tags=2, silent_from_s={1: 20.0})
    b = syn.Person('w2', lambda t: (-8.0 - 4.0 * math.sin(0.2 * t), -6.0), 2, tags=2)
    sc = syn.Scenario([a, b], 80.0, noise=syn.Noise(advert_period_s=1.0, loss_prob=0.1))
    tr = syn.run(sc, seed=4)
    labels = [(st, wid) for t, lab in zip(tr.t_s, tr.labels, strict=True) if t >= 40.0
              for tid, (st, wid) in lab.items() if tr.truth[tid] == 'w1']
    assert labels and all(st != STALE for st, _ in labels)
    assert sum(st == MATCHED and wid == 'w1' for st, wid in labels) >= 0.9 * len(labels)
    assert all(wid in ('', 'w1') for _, wid in labels)


def test_both_tags_feed_one_worker_reported_under_his_first_beacon() -> None:
    p = syn.Person('w1', None, 1, tags=2)
    f = IdentityFusion(FusionConfig(), syn.registry_for([p]))
    t0 = 1_700_000_000 * 10**9
    rng = np.random.default_rng(0)
    res = None
    for k in range(400):
        t_s = 0.1 * k
        x = 20.0 - 0.4 * t_s  # walking towards the machine: the body blocks neither tag
        d = math.hypot(x, 1.5)
        if k % 10 == 0:  # tag 0 at whole seconds, tag 1 half a second later
            f.add_sighting(syn.beacon_of(p, 0), t0 + int(t_s * 1e9),
                           round(-63 - 20 * math.log10(d) + rng.normal(0, 2)), -63.0)
        if k % 10 == 5:
            f.add_sighting(syn.beacon_of(p, 1), t0 + int(t_s * 1e9),
                           round(-63 - 20 * math.log10(d) + rng.normal(0, 2)), -63.0)
        res = f.update([TrackObs(7, x, 0.0)], t0 + int(t_s * 1e9))
    assert f.counters['sightings'] == 80 and f.counters['sightings_unfused'] == 0
    ident = res.tracks[7]
    assert ident.status == MATCHED and ident.worker.worker_id == 'w1'
    assert ident.values()['beacon'] == syn.beacon_of(p, 0)
    f.update([], t0 + int(40.5 * 1e9))  # the track ends: the worker is reported once
    res = f.update([], t0 + int(40.6 * 1e9))
    assert [b.beacon for b in res.beacons] == [syn.beacon_of(p, 0)]


def test_the_body_shadows_the_pocket_away_from_the_antenna() -> None:
    # walking +y at x = 5 m past an antenna at the origin: the antenna is on his left
    f = IdentityFusion(FusionConfig(pocket_facing_deg=45.0))
    tt = np.arange(0, 50) * 100_000_000
    xy = np.column_stack([np.full(50, 5.0), np.linspace(-2.5, 2.5, 50),
                          np.zeros(50), np.zeros(50)])
    t = tt[10:40:3]
    tag = np.arange(t.size) % 2
    _, rows, walking = f.pocket_blocking(tt, xy, t, tag)
    assert walking.all() and rows.shape == (2, t.size)
    left_first, right_first = rows
    # tag 0 in the left pocket: it faces the antenna, tag 1 is behind the body
    assert np.all(left_first[tag == 0] < 0.01) and np.all(left_first[tag == 1] > 0.99)
    assert np.all(right_first[tag == 0] > 0.99) and np.all(right_first[tag == 1] < 0.01)
