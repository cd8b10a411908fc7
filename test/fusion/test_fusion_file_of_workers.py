"""Workers walking one behind the other, whose tracks break and are re-born: never a wrong name."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_cw_safety.fusion import synthetic as syn
from ros_cw_safety.fusion.identity import FusionConfig, IdentityFusion

S = 1_000_000_000


def _shuttle(offset_m: float) -> syn.Path:
    """Radially out 7 m and back at 1 m/s, 3 s waits, starting ``offset_m`` further out."""
    ux, uy = 0.83, -0.55

    def path(t: float) -> tuple[float, float]:
        ph = t % 20.0
        r = ph if ph < 7.0 else 7.0 if ph < 10.0 else 17.0 - ph if ph < 17.0 else 0.0
        d = 9.0 + offset_m + r
        return d * ux, d * uy

    return path


def _hidden(*spans: tuple[float, float]):
    return lambda t: not any(a <= t < b for a, b in spans)


@pytest.mark.parametrize('seed', [2, 5, 9])
def test_a_file_of_workers_with_broken_tracks_never_carries_a_wrong_name(seed: int) -> None:
    # 1.8 m apart on one radial line: one antenna sees three nearly equal distance series,
    # offset by ~1.5 dB that a tag's calibration could as well explain. The two behind are
    # occluded now and then and come back on new tracks (as the crowded scenario's file).
    people = [syn.Person('w1', _shuttle(0.0), 1),
              syn.Person('w2', _shuttle(1.8), 2, visible=_hidden((9.0, 13.0), (33.0, 37.0))),
              syn.Person('w3', _shuttle(3.6), 3,
                         visible=_hidden((9.5, 12.0), (25.5, 27.0), (44.0, 47.0)))]
    tr = syn.run(syn.Scenario(people, 60.0), FusionConfig(), seed=seed)
    wrong = [(t, tid, wid) for t, lab in zip(tr.t_s, tr.labels, strict=True)
             for tid, (_, wid) in lab.items() if wid and wid != tr.truth[tid]]
    assert not wrong, f'wrong names (t, track, worker): {wrong[:3]}'


def test_the_shared_not_tracked_baseline_sums_to_the_fit_of_the_whole_window() -> None:
    # Shared out per sighting, any span's baseline is a part of one fit: pairs of a beacon
    # over different spans compare against the same explanation.
    rng = np.random.default_rng(0)
    t = (np.cumsum(rng.uniform(0.7, 1.3, 30)) * S).astype(np.int64)
    rss = -80.0 + 0.3 * (t - t[0]) / S + rng.normal(0, 4, t.size)
    tx = np.full(t.size, -63.0)
    f = IdentityFusion(FusionConfig())
    w, free = f.free_baseline(t, rss, tx)
    assert free.shape == t.shape and np.all(free >= 0.0)
    assert math.isclose(float(free.sum()), f._fit_free(rss - tx, w, t), rel_tol=1e-9)


def _across(t: float) -> tuple[float, float]:
    """Walks across the view 8 m in front of the antenna, 12 m each way at 1 m/s."""
    ph = t % 24.0
    return 8.0, -6.0 + (ph if ph < 12.0 else 24.0 - ph)


def _mirrored(t: float) -> tuple[float, float]:
    """Behind the machine, half a lap out of step: always at _across's distance."""
    ph = (t + 12.0) % 24.0
    return -8.0, -6.0 + (ph if ph < 12.0 else 24.0 - ph)


@pytest.mark.parametrize('seed', [1, 2, 4])
def test_an_unseen_worker_at_a_tracked_walkers_distance_leaves_the_walker_unnamed(
        seed: int) -> None:
    # Out of the LiDAR's view, w2 keeps the same distance to the antenna as w1, who walks
    # across the view: the two beacons' series fit w1's track alike (each walker's facing
    # differs, so by noise one fits better). 'Not tracked' must keep an unseen worker with
    # the track's distance series as an explanation wherever he is, not only right behind
    # the track (a prior that grew with the walker's sweep across the view named w2 on all
    # three of these seeds).
    people = [syn.Person('w1', _across, 1),
              syn.Person('w2', _mirrored, 2, visible=lambda t: False)]
    tr = syn.run(syn.Scenario(people, 60.0), FusionConfig(), seed=seed)
    wrong = [(t, tid, wid) for t, lab in zip(tr.t_s, tr.labels, strict=True)
             for tid, (_, wid) in lab.items() if wid and wid != tr.truth[tid]]
    assert not wrong, f'wrong names (t, track, worker): {wrong[:3]}'
