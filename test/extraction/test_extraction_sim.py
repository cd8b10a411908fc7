"""
The issue's accuracy targets on simulated sites, scored with the simulator's per-point truth.

30 revolutions spread over each 60 s scenario (every 2 s), so the runtime stays modest; the
first 10 s are the static map's learning period (processed, not scored: a cone is a worker-sized
object until it has stood still for a few seconds). The scoring rules are in extraction_sim.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from extraction_sim import evaluate, scenario_config, sloped
from ros_cw_safety.sim import load_scenario

SPREAD = range(0, 600, 20)
LEARN = 100


@pytest.fixture(scope='module')
def fixed_site():
    return evaluate('fixed_site', SPREAD, score_from=LEARN)


@pytest.fixture(scope='module')
def backhoe_swing():
    return evaluate('backhoe_swing', SPREAD, score_from=LEARN)


def test_ground_precision_and_recall_exceed_098_on_the_flat_fixed_site(fixed_site) -> None:
    s = fixed_site
    assert s.ground_precision() >= 0.98 and s.ground_recall() >= 0.98, s.summary()


def test_ground_precision_and_recall_exceed_095_on_a_sloped_site_with_a_pit() -> None:
    # fixed_site tilted 4.6 deg along x and 2.3 deg along y, its 1.4 m pit kept.
    s = evaluate(sloped('fixed_site', 0.08, 0.04), range(0, 600, 40),
                 cfg=scenario_config('fixed_site'))
    assert s.ground_precision() >= 0.95 and s.ground_recall() >= 0.95, s.summary()


def test_workers_on_a_sloped_site_are_found_and_cones_become_static() -> None:
    s = evaluate(sloped('fixed_site', 0.08, 0.04), SPREAD, cfg=scenario_config('fixed_site'),
                 score_from=LEARN)
    assert s.worker_recall() >= 0.98, (s.summary(), s.missed)
    assert s.worker_precision() >= 0.98, s.summary()
    assert s.ground_precision() >= 0.95 and s.ground_recall() >= 0.95, s.summary()


def test_standing_workers_within_15_m_have_recall_and_precision_098_on_the_fixed_site(
        fixed_site) -> None:
    s = fixed_site
    assert s.upright['tp'] + s.upright['fn'] >= 40  # enough upright worker samples to judge
    assert s.worker_recall() >= 0.98, (s.summary(), s.missed)
    assert s.worker_precision() >= 0.98, s.summary()


def test_standing_workers_within_15_m_have_recall_and_precision_098_on_the_swinging_machine(
        backhoe_swing) -> None:
    s = backhoe_swing
    assert s.upright['tp'] + s.upright['fn'] >= 40  # enough upright worker samples to judge
    assert s.worker_recall() >= 0.98, (s.summary(), s.missed)
    assert s.worker_precision() >= 0.98, s.summary()


def test_ground_is_found_from_the_swinging_machine(backhoe_swing) -> None:
    s = backhoe_swing
    assert s.ground_precision() >= 0.95 and s.ground_recall() >= 0.95, s.summary()


def _low_bodies(posture: str, per_rev: int = 6):
    """Test bodies around the fixed_site sensor within 10 m, clear of statics and each other."""
    scn = load_scenario('fixed_site')
    blocked = [(o.x, o.y, max(o.size_x, o.size_y) / 2 + 0.6) for o in scn.statics]
    blocked.append((scn.machine.x, scn.machine.y, 4.5))
    blocked.append((scn.pit.x, scn.pit.y, 2.2))

    def place(sim, n: int) -> None:
        rng = np.random.default_rng(n)
        az = np.linspace(-np.pi, np.pi, per_rev, endpoint=False) + rng.uniform(0, 1.0)
        for j, a in enumerate(az):
            r = rng.uniform(2.0, 10.0)
            x, y = r * np.cos(a), r * np.sin(a)
            if any(np.hypot(x - bx, y - by) < br for bx, by, br in blocked):
                continue
            sim.add_test_body(float(x), float(y), posture=posture, object_id=f'probe_{j}',
                              yaw=float(rng.uniform(0, 2 * np.pi)))
    return place


@pytest.mark.parametrize('posture', ['crouching', 'sitting'])
def test_crouching_and_sitting_workers_within_10_m_have_recall_095(posture: str) -> None:
    scn = dataclasses.replace(load_scenario('fixed_site'), workers=())
    s = evaluate(scn, range(0, 600, 30), cfg=scenario_config('fixed_site'),
                 bodies=_low_bodies(posture))
    assert s.low['tp'] + s.low['fn'] >= 40
    assert s.low_recall() >= 0.95, (s.summary(), s.missed)


@pytest.mark.xfail(strict=True, reason=(
    'the level roof mount sees the bucket only round the dump (>= 5 points in 46 of 300 '
    'revolutions, 15 %: it is 15-65 deg below the sensor over the cycle), and there the '
    "simulator's dump pose puts it inside the parked truck's body, 0.3 m past its near side "
    'and below its 2.3 m rim: 7-44 points on the two lowest lasers, interleaved with the '
    "side's returns in range (3.40-3.76 m vs 3.53 m), one cluster with the truck and the arm "
    'and in the static voxels of the truck: no split separates them'))
def test_the_bucket_is_identified_in_95_percent_of_revolutions_it_is_seen_in() -> None:
    # The bucket is in view of the machine's scanner only while lifted (below the lowest
    # laser while digging): score the revolutions of the cycle where it returns points.
    s = evaluate('backhoe_swing', range(90, 130, 2), warmup=0)
    assert s.bucket['revs'] >= 5, s.summary()
    assert s.bucket_rate() >= 0.95, s.summary()


def _truck_clear_of_the_dump():
    """backhoe_swing with the truck 1.1 m farther off: the bucket hangs 0.35 m before its side."""
    scn = load_scenario('backhoe_swing')
    statics = tuple(dataclasses.replace(o, y=6.7) if o.object_id == 'truck' else o
                    for o in scn.statics)
    return dataclasses.replace(scn, statics=statics)


def test_the_bucket_clear_of_the_truck_is_the_far_end_of_the_front() -> None:
    # The front (boom, arm, bucket) split off in its corridor round the boom plane: the bucket
    # is its far end. With the level mount only the bucket's top shows, on the lowest lasers.
    cfg = scenario_config('backhoe_swing')  # the installation's front corridor (0.6 m)
    assert cfg.machine.front_half_width_m > 0.0
    s = evaluate(_truck_clear_of_the_dump(), range(90, 130, 2), cfg=cfg, warmup=0)
    assert s.bucket['revs'] >= 5, s.summary()
    assert s.bucket_rate() >= 0.95, s.summary()
