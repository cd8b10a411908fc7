"""Identity fusion on synthetic distance series: never a guess, labels that stick."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_cw_safety import contract
from ros_cw_safety.fusion import synthetic as syn
from ros_cw_safety.fusion.identity import FusionConfig, IdentityFusion, TrackObs

MATCHED, AMBIGUOUS = contract.IDENTITY_MATCHED, contract.IDENTITY_AMBIGUOUS


def _line(p0, p1, t0, t1):
    """Walk from p0 (before t0) to p1 (after t1) at constant speed."""
    def path(t):
        a = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
        return p0[0] + a * (p1[0] - p0[0]), p0[1] + a * (p1[1] - p0[1])
    return path


def _labels_of(trace, person, t_from=0.0, t_to=math.inf):
    tids = {tid for tid, name in trace.truth.items() if name == person}
    return [lab[tid] for t, lab in zip(trace.t_s, trace.labels, strict=True)
            if t_from <= t < t_to for tid in tids if tid in lab]


def test_workers_who_swap_places_keep_their_own_names() -> None:
    # w1 walks out from 5 m to 22 m while w2 walks in from 22 m to 5 m, then both stay.
    a = syn.Person('w1', _line((5.0, 0.0), (0.0, 22.0), 20.0, 35.0), 1)
    b = syn.Person('w2', _line((0.0, -22.0), (-5.0, 0.0), 20.0, 35.0), 2)
    sc = syn.Scenario([a, b], 90.0)
    tr = syn.run(sc, seed=1)
    for who in ('w1', 'w2'):
        labels = _labels_of(tr, who)
        assert all(wid in ('', who) for _, wid in labels), f'{who} got another name'
        late = _labels_of(tr, who, t_from=50.0)  # 15 s after the swap ends
        assert sum(st == MATCHED for st, _ in late) >= 0.9 * len(late)
    assert syn.score(sc, tr).flips == 0


def test_two_workers_at_the_same_distance_are_ambiguous_until_their_paths_diverge() -> None:
    # Same radius (10 m) on opposite sides for 30 s, then w1 comes in to 4 m, w2 out to 20 m.
    a = syn.Person('w1', _line((10.0, 0.0), (4.0, 0.0), 30.0, 36.0), 1)
    b = syn.Person('w2', _line((-10.0, 0.0), (-20.0, 0.0), 30.0, 40.0), 2)
    sc = syn.Scenario([a, b], 70.0, noise=syn.Noise(shadow_prob=0.0))
    tr = syn.run(sc, seed=2)
    for who in ('w1', 'w2'):
        early = _labels_of(tr, who, t_to=30.0)
        assert all(st != MATCHED for st, _ in early), f'{who} was guessed before diverging'
        assert sum(st == AMBIGUOUS for st, _ in early[60:]) >= 0.9 * len(early[60:])
        late = _labels_of(tr, who, t_from=50.0)
        assert late and all(st == MATCHED and wid == who for st, wid in late)


@pytest.mark.xfail(strict=True, reason=(
    'open: no wrong label any more (w1\'s beacon never takes w2\'s track), but w1 stands '
    'still at 6 m and w2 walks 0.15 m/s, so neither track\'s predicted RSSI changes by '
    'min_trend_db (3 dB) in the window: neither is ever MATCHED, and w1\'s beacon stays '
    'AMBIGUOUS (it fits w2\'s track) instead of NO_CANDIDATE after w1 leaves view.'))
def test_worker_walking_out_of_view_leaves_a_beacon_without_track_and_no_wrong_label() -> None:
    a = syn.Person('w1', _line((6.0, 2.0), (6.0, 2.0), 0.0, 1.0), 1, visible=lambda t: t < 30.0)
    b = syn.Person('w2', _line((-15.0, 3.0), (-12.0, -6.0), 0.0, 60.0), 2)
    sc = syn.Scenario([a, b], 60.0)
    tr = syn.run(sc, seed=3)
    assert any(st == MATCHED and wid == 'w1' for st, wid in _labels_of(tr, 'w1'))
    w1_beacon = syn.beacon_of(a)
    after = [(lab, bec) for t, lab, bec in zip(tr.t_s, tr.labels, tr.beacons, strict=True)
             if t > 32.0]
    assert all(w1_beacon in bec for _, bec in after), 'w1 beacon not reported without track'
    assert all(bec[w1_beacon] == contract.IDENTITY_NO_CANDIDATE for _, bec in after[20:])
    assert all(wid != 'w1' for lab, _ in after for _, wid in lab.values())
    assert all(wid in ('', 'w2') for _, wid in _labels_of(tr, 'w2'))


def test_untagged_visitor_never_carries_a_workers_name_on_a_busy_site() -> None:
    for seed in (0, 3):
        sc = syn.site(n_tagged=4, n_untagged=2, duration_s=60.0, seed=seed)
        tr = syn.run(sc, seed=seed)
        s = syn.score(sc, tr)
        assert s.untagged_named_s == 0.0
        assert s.accuracy >= 0.95


def test_no_sightings_at_all_makes_every_identity_stale() -> None:
    f = IdentityFusion(FusionConfig(), syn.registry_for([syn.Person('w1', None, 1)]))
    res = f.update([TrackObs(1, 5.0, 0.0)], 10**18)
    assert res.tracks[1].status == contract.IDENTITY_STALE
    assert res.tracks[1].values()['worker_name'] == ''


def _feed(f, beacon, track_xy, t0_s, t1_s, rssi_fn, step_s=0.1, classes='worker'):
    res = None
    rng = np.random.default_rng(0)
    for k in range(int((t1_s - t0_s) / step_s)):
        t = t0_s + k * step_s
        if beacon and k % 5 == 0:
            f.add_sighting(beacon, int(t * 1e9), rssi_fn(t) + rng.normal(0, 1.0), -63.0)
        res = f.update([TrackObs(tid, x, y, classes) for tid, (x, y) in track_xy.items()],
                       int(t * 1e9))
    return res


def test_a_matched_track_turns_stale_when_its_beacon_goes_silent() -> None:
    p = syn.Person('w1', None, 1)
    # match_llr 3: a lone straight walk reaches MATCHED quickly (at the default it can take
    # longer than this test's 20 s); what is tested here is the turn to STALE.
    f = IdentityFusion(FusionConfig(sightings_stale_s=100.0, match_llr=3.0),
                       syn.registry_for([p]))
    key = syn.beacon_of(p)
    d = lambda t: math.hypot(4 + 0.2 * t, 0.0, 1.0)  # noqa: E731
    pos = {}

    def rssi(t):
        return -63 - 20 * math.log10(d(t))

    for k in range(200):
        t = k * 0.1
        pos[1] = (4 + 0.2 * t, 0.0)
        if k % 5 == 0:
            f.add_sighting(key, int(t * 1e9), rssi(t), -63.0)
        res = f.update([TrackObs(1, *pos[1])], int(t * 1e9))
    assert res.tracks[1].status == MATCHED
    assert res.tracks[1].values()['worker_id'] == 'w1'
    for k in range(200, 320):  # 12 s of silence > beacon_timeout_s
        res = f.update([TrackObs(1, 4 + 0.02 * k, 0.0)], int(k * 0.1 * 1e9))
    assert res.tracks[1].status == contract.IDENTITY_STALE


def test_buckets_and_static_objects_are_never_given_a_worker_identity() -> None:
    p = syn.Person('w1', None, 1)
    f = IdentityFusion(FusionConfig(), syn.registry_for([p]))
    res = _feed(f, syn.beacon_of(p), {7: (5.0, 0.0)}, 0.0, 20.0,
                lambda t: -63 - 20 * math.log10(math.hypot(5.0, 1.0)), classes='bucket')
    assert res.tracks[7].status == contract.IDENTITY_NO_CANDIDATE
    assert [b.status for b in res.beacons] == [contract.IDENTITY_NO_CANDIDATE]


def test_unknown_beacons_are_not_fused_unless_configured() -> None:
    f = IdentityFusion(FusionConfig(), syn.registry_for([]))
    assert not f.add_sighting('x/1/1', 0, -70.0, -63.0)
    assert IdentityFusion(FusionConfig(fuse_unknown_beacons=True)).add_sighting(
        'x/1/1', 0, -70.0, -63.0)



def _named_on_new_track_after_s(cfg: FusionConfig, back_s: float) -> float | None:
    """w1 (named) leaves the LiDAR's view at 30 s and is back at ``back_s`` on a new track."""
    def path(t: float) -> tuple[float, float]:
        return 4.0 + 14.0 * abs(math.sin(math.pi * t / 40.0)), 1.0
    a = syn.Person('w1', path, 1, tags=2, visible=lambda t: not 30.0 <= t < back_s)
    b = syn.Person('w2', lambda t: (-8.0 - 4.0 * math.sin(0.2 * t), -6.0), 2, tags=2)
    sc = syn.Scenario([a, b], back_s + 20.0,
                      noise=syn.Noise(advert_period_s=1.0, loss_prob=0.1))
    tr = syn.run(sc, cfg, seed=4)
    old = [tid for tid, n in tr.truth.items() if n == 'w1' and tr.birth_s[tid] < 30.0]
    assert any(lab.get(tid) == (MATCHED, 'w1') for lab in tr.labels for tid in old)
    new = next(tid for tid, n in tr.truth.items() if n == 'w1' and tr.birth_s[tid] > 30.0)
    for t, lab in zip(tr.t_s, tr.labels, strict=True):
        if lab.get(new, ('', ''))[0] == MATCHED:
            assert lab[new][1] == 'w1'
            return t - tr.birth_s[new]
    return None


def test_a_late_hand_off_waits_for_its_span_of_evidence_a_prompt_one_does_not() -> None:
    cfg = FusionConfig()
    # back 2 s later: the tracker re-acquired him, the label continues at once
    prompt = _named_on_new_track_after_s(cfg, 32.0)
    assert prompt is not None and prompt < cfg.min_match_span_s
    # back 10 s later he could have walked 15 m: the new track needs its own evidence
    late = _named_on_new_track_after_s(cfg, 40.0)
    assert late is not None and cfg.min_match_span_s - 0.1 <= late < cfg.min_match_span_s + 3
    early = _named_on_new_track_after_s(FusionConfig(min_match_span_s=0.0), 40.0)
    assert early is not None and early < late  # what named w3's young track w2
