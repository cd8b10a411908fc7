"""Static versus moving: what the learned background may and may not silence."""

from __future__ import annotations

import numpy as np
from extraction_scenes import Box, Scene, revolution, worker
from ros_cw_safety import contract
from ros_cw_safety.extraction import ExtractionConfig, Extractor
from ros_cw_safety.extraction.config import BackgroundConfig

# A short memory so that a few seconds of revolutions make the background.
FAST = BackgroundConfig(mode='fixed', time_constant_s=5.0, static_after_s=2.0)
REV_NS = 100_000_000


def _near(res, x: float, y: float, radius: float = 0.6) -> np.ndarray:
    c = res.candidates
    return c[np.hypot(c['x'] - x, c['y'] - y) < radius]


def _run(ex: Extractor, scene: Scene, first: int, n: int):
    res = None
    for i in range(first, first + n):
        pts, _ = revolution(scene, seed=i)
        res = ex.process(pts, i * REV_NS)
    return res


def test_a_crouching_person_who_never_moved_stays_a_worker_while_a_cone_becomes_static(
) -> None:
    # Both there from the first revolution and never moving, both low (weak): only the
    # shape tells them apart. Four static_after_s of keeping still.
    crouching = worker(5.0, -3.0, crouch=True)
    cone = Box(7.0, 5.0, 0.38, 0.38, 0.7, kind='cone')
    ex = Extractor(ExtractionConfig(background=FAST))
    res = _run(ex, Scene(boxes=[crouching, cone]), 0, 80)
    w = _near(res, crouching.x, crouching.y)
    k = _near(res, cone.x, cone.y)
    assert w.size == 1 and w['object_class'][0] == contract.CLASS_WORKER
    assert w['moving'][0] == 1
    assert k.size == 1 and k['object_class'][0] == contract.CLASS_STATIC and k['moving'][0] == 0


def _pillar_against_a_wall(seen_alone_first: bool) -> np.ndarray:
    # A person-shaped pillar 5 cm in front of a wall is one cluster with it (not a worker) and
    # is learned with it; the wall taken away, the pillar alone looks like a confident worker.
    pillar = worker(7.6, 1.0)
    wall = Box(8.0, 0.0, 0.3, 4.0, 2.0, kind='wall')
    ex = Extractor(ExtractionConfig(background=FAST))
    first = 0
    if seen_alone_first:
        # A worker seen on that spot as a worker (an agent) before he stood merged with it.
        res = _run(ex, Scene(boxes=[pillar]), 0, 5)
        assert _near(res, pillar.x, pillar.y)['object_class'][0] == contract.CLASS_WORKER
        first = 5
    res = _run(ex, Scene(boxes=[pillar, wall]), first, 60)
    merged = _near(res, pillar.x, pillar.y, 1.5)
    assert not np.any(merged['object_class'] == contract.CLASS_WORKER)
    res = _run(ex, Scene(boxes=[pillar]), first + 60, 3)
    return _near(res, pillar.x, pillar.y)


def test_a_person_shaped_piece_of_learned_background_is_static() -> None:
    p = _pillar_against_a_wall(seen_alone_first=False)
    assert p.size == 1 and p['object_class'][0] == contract.CLASS_STATIC and p['moving'][0] == 0


def test_a_worker_seen_on_that_spot_before_he_was_learned_with_the_wall_stays_a_worker(
) -> None:
    p = _pillar_against_a_wall(seen_alone_first=True)
    assert p.size == 1 and p['object_class'][0] == contract.CLASS_WORKER and p['moving'][0] == 1


def test_a_person_learned_while_crouching_far_off_is_a_worker_again_when_he_stands_up() -> None:
    # 16 m off a crouching person shows on one ring: a weak candidate learned into the map
    # while he keeps still (static). Standing up where he crouched, most of his points are new
    # voxels above the learned ones: he must be a moving worker at once, not background.
    x, y = 12.8, 9.6
    ex = Extractor(ExtractionConfig(background=FAST))
    res = _run(ex, Scene(boxes=[worker(x, y, crouch=True)]), 0, 80)
    crouched = _near(res, x, y)
    assert crouched.size == 1 and crouched['moving'][0] == 0  # learned: the case under test
    for i in range(80, 83):
        pts, _ = revolution(Scene(boxes=[worker(x, y)]), seed=i)
        res = ex.process(pts, i * REV_NS)
        stood = _near(res, x, y)
        assert stood.size == 1 and stood['object_class'][0] == contract.CLASS_WORKER
        assert stood['moving'][0] == 1


def test_a_column_is_an_agents_only_once_confident_workers_were_on_it_in_two_revolutions(
) -> None:
    # One revolution's false worker (a window onto a truck's side between the arm's pieces)
    # must not protect what shows there for minutes; a person is there in every revolution.
    from ros_cw_safety.extraction.background import StaticMap

    smap = StaticMap(BackgroundConfig(mode='fixed'))
    here, there = np.array([[12.3, 3.0, 0.0]]), np.array([[2.0, 6.0, 0.0]])
    smap.mark_agents(here, 0)
    assert not smap.agent_recent(here, 1 * REV_NS)[0]
    smap.mark_agents(there, 30 * REV_NS)  # 3 s later: beyond max_gap_s of the first mark
    smap.mark_agents(here, 30 * REV_NS)
    assert not smap.agent_recent(here, 31 * REV_NS)[0]
    smap.mark_agents(there, 31 * REV_NS)
    assert smap.agent_recent(there, 100 * REV_NS)[0]
    assert not smap.agent_recent(here, 100 * REV_NS)[0]


def test_a_confident_workers_centroid_protects_its_spot_only_when_seen_again_next_revolution(
) -> None:
    from ros_cw_safety.extraction.background import StaticMap

    smap = StaticMap(BackgroundConfig(mode='fixed'))
    once, twice = np.array([[12.35, 2.6]]), np.array([[2.0, 6.0]])
    smap.mark_agent_centres(np.vstack([once, twice]), 0)
    smap.mark_agent_centres(twice + 0.1, 1 * REV_NS)  # he walked 0.14 m
    # Young marks may still be confirmed: both count for max_gap_s (2 s).
    assert smap.agent_near(once[0], 10 * REV_NS, 0.6)
    # Later only the confirmed one (the false worker of one revolution protects nothing).
    assert not smap.agent_near(once[0], 50 * REV_NS, 0.6)
    assert smap.agent_near(twice[0], 50 * REV_NS, 0.6)
    assert smap.agent_near(twice[0], 2000 * REV_NS, 0.6)  # within agent_memory_s (300 s)
    assert not smap.agent_near(twice[0], 3100 * REV_NS, 0.6)
