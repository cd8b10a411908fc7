"""Workers, the bucket and static objects in analytic scenes with truth."""

from __future__ import annotations

import numpy as np
from extraction_eval import Score, score_objects
from extraction_scenes import Box, Scene, revolution, worker
from ros_cw_safety import contract
from ros_cw_safety.extraction import ExtractionConfig, Extractor
from ros_cw_safety.extraction.config import GroundConfig, MachineConfig

CLUTTER = [Box(22, -12, 2.5, 6.5, 3.0, 0.3, kind='truck'),
           Box(7, -6, 0.38, 0.38, 0.7, kind='cone'),
           Box(9, 4, 0.06, 0.06, 1.0, kind='post'), Box(-12, 10, 4.0, 1.5, 1.2, kind='spoil')]


def _ring_of_workers(rng: np.random.Generator, n: int, r_max: float, crouch: bool) -> list[Box]:
    # Spread in azimuth so that no worker hides another (occlusion is not what is tested).
    az = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, 0.3)
    r = rng.uniform(3.0, r_max, n)
    return [worker(float(ri * np.cos(a)), float(ri * np.sin(a)), crouch=crouch,
                   yaw=float(rng.uniform(0, np.pi))) for ri, a in zip(r, az, strict=True)]


def _score(crouch: bool, r_max: float, revs: int = 6) -> Score:
    rng = np.random.default_rng(1 if crouch else 0)
    score = Score()
    for i in range(revs):
        people = _ring_of_workers(rng, 7, r_max, crouch)
        # Clutter kept away from the people's bearings.
        scene = Scene(boxes=people + CLUTTER)
        pts, labels = revolution(scene, seed=i)
        res = Extractor().process(pts, i * 100_000_000)
        # Visible workers only: close to a 2 m-high sensor a crouching person is under the
        # lowest laser (-15 deg), as in the simulator's truth ('visible', n_points).
        seen = np.bincount(labels, minlength=len(people) + 1)[1:len(people) + 1]
        truth = [(b.x, b.y, crouch) for b, n in zip(people, seen, strict=True) if n >= 10]
        score_objects(score, res.candidates, truth)
    return score


def test_standing_workers_within_15_m_are_found_with_recall_and_precision_098() -> None:
    s = _score(crouch=False, r_max=15.0)
    assert s.workers['tp'] + s.workers['fn'] >= 40
    assert s.worker_recall() >= 0.98, s.missed
    assert s.worker_precision() >= 0.98, s.workers


def test_crouching_workers_within_10_m_are_found_with_recall_095() -> None:
    s = _score(crouch=True, r_max=10.0)
    assert s.crouching['tp'] + s.crouching['fn'] >= 40
    assert s.crouching_recall() >= 0.95, s.missed


def test_the_bucket_is_the_closest_candidate_in_the_arm_sector_in_95_percent_of_revolutions(
) -> None:
    cfg = ExtractionConfig(machine=MachineConfig(on_machine=True, arm_azimuth_deg=0.0,
                                                 arm_half_width_deg=30.0, reach_min_m=2.0,
                                                 reach_max_m=9.0))
    ex = Extractor(cfg)
    score = Score()
    beside = worker(2.5, 3.0)  # a worker beside the cab, closer than the bucket
    for i in range(40):
        t = i * 0.1
        bx = 6.0 + 2.0 * np.sin(t)  # the arm reaches out and back
        bz = 0.6 + 1.0 * (0.5 + 0.5 * np.cos(t))  # lifted and lowered
        bucket = Box(bx, 0.2 * np.sin(2 * t), 1.0, 1.1, 0.8, z0=bz, kind='bucket')
        pts, _ = revolution(Scene(boxes=[bucket, beside, *CLUTTER]), seed=i)
        res = ex.process(pts, i * 100_000_000)
        score_objects(score, res.candidates, [(beside.x, beside.y, False)], bucket_xy=(bx, 0.0))
    assert score.bucket_rate() >= 0.95, score.bucket
    assert score.worker_recall() == 1.0


def test_a_parked_truck_becomes_static_but_a_worker_standing_still_remains_a_moving_worker(
) -> None:
    ex = Extractor()
    still = worker(6.0, -4.0)
    truck = Box(12, 6, 2.5, 6.5, 3.0, 0.2, kind='truck')
    for i in range(80):  # 8 s at 10 Hz
        pts, _ = revolution(Scene(boxes=[still, truck]), seed=i)
        res = ex.process(pts, i * 100_000_000)
    c = res.candidates
    w = c[np.hypot(c['x'] - still.x, c['y'] - still.y) < 0.7]
    t = c[np.hypot(c['x'] - truck.x, c['y'] - truck.y) < 3.0]
    assert w.size == 1 and w['object_class'][0] == contract.CLASS_WORKER and w['moving'][0] == 1
    assert t.size >= 1 and np.all(t['moving'] == 0)
    assert res.static_map_used


def test_without_a_pose_a_moving_scanner_skips_the_static_map_and_reports_it() -> None:
    from ros_cw_safety.extraction.config import BackgroundConfig

    ex = Extractor(ExtractionConfig(background=BackgroundConfig(mode='odometry')))
    pts, _ = revolution(Scene(boxes=[Box(12, 6, 2.5, 6.5, 3.0, kind='truck')]), seed=0)
    res = ex.process(pts, 0, sensor_pose=None)
    assert not res.static_map_used
    assert np.all(res.candidates['moving'] == 1)
    res = ex.process(pts, 100_000_000, sensor_pose=np.eye(4))
    assert res.static_map_used


def _thin_map():
    from ros_cw_safety.extraction.background import StaticMap
    from ros_cw_safety.extraction.config import BackgroundConfig

    return StaticMap(BackgroundConfig(mode='odometry'))


def test_a_one_ring_piece_continuing_a_line_of_earlier_thin_hits_is_a_rope() -> None:
    # A swinging scanner's lowest laser cuts a rope along y = -7 at a new x each revolution.
    smap = _thin_map()
    for k, x in enumerate(np.linspace(-3.0, 0.0, 8)):
        smap.mark_thin(np.array([[x, -7.0, -2.1], [x + 0.2, -7.02, -2.1]]), k * 100_000_000)
    assert smap.on_thin_line(np.array([1.0, -7.0]), 900_000_000)
    # Off the line (a crouching person 1.5 m from the rope) is not on it.
    assert not smap.on_thin_line(np.array([1.0, -5.5]), 900_000_000)


def test_a_crouching_workers_own_hits_do_not_make_a_line() -> None:
    # One person crouching for a minute: his hits pile up within his own footprint.
    smap = _thin_map()
    rng = np.random.default_rng(0)
    for k in range(600):
        p = np.array([[6.0, 2.0, -1.0]]) + rng.normal(0, 0.15, (3, 3))
        smap.mark_thin(p, k * 100_000_000)
    assert not smap.on_thin_line(np.array([6.0, 2.0]), 600 * 100_000_000)


def test_a_confident_workers_recent_position_is_remembered_finer_than_the_columns() -> None:
    smap = _thin_map()
    smap.mark_agent_centres(np.array([[1.4, -6.4]]), 0)
    assert smap.agent_near(np.array([1.5, -6.7]), 10**9, 0.45)
    assert not smap.agent_near(np.array([1.4, -7.0]), 10**9, 0.45)
    assert not smap.agent_near(np.array([1.5, -6.7]), 400 * 10**9, 0.45)  # memory is 300 s


def test_a_cone_hidden_by_a_passing_worker_keeps_its_static_memory() -> None:
    from ros_cw_safety.extraction.background import StaticMap
    from ros_cw_safety.extraction.config import BackgroundConfig

    smap = StaticMap(BackgroundConfig(mode='fixed', time_constant_s=5.0, static_after_s=2.0))
    cone = np.array([[6.1, 0.9, -1.0], [6.15, 0.85, -0.8]])
    other = np.array([[-6.1, -0.9, -1.0]])  # a second cone nobody walks past
    for k in range(40):  # 4 s seen
        smap.update(np.vstack([cone, other]), k * 100_000_000)
    smap.track_small(np.vstack([cone, other]))
    assert smap.static_mask(cone, 40 * 100_000_000).all()
    # 6 s (more than a time constant) with a worker at 3 m in front of the first cone.
    width = 1800
    image = np.full((16, width), np.inf)
    col = int(np.arctan2(0.9, 6.1) / (2 * np.pi) * width)
    image[:, col - 5:col + 6] = 3.0
    for k in range(40, 100):
        smap.update(np.zeros((0, 3)), k * 100_000_000)
        smap.hold_occluded(image, None, k * 100_000_000)
    assert smap.static_mask(cone, 100 * 100_000_000).all()
    assert not smap.static_mask(other, 100 * 100_000_000).any()


def test_the_vectorised_union_find_gives_scipys_connected_components() -> None:
    from ros_cw_safety.extraction.clustering import components
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(0)
    for trial in range(100):
        n = int(rng.integers(1, 300))
        if trial % 3 == 0:  # a long chain in random order (a wall, a rope)
            perm = rng.permutation(n)
            a, b = perm[:-1], perm[1:]
        else:
            a, b = rng.integers(0, n, (2, int(rng.integers(0, 400))))
        k, lab = components(n, a, b)
        graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
        k2, lab2 = connected_components(graph, directed=False)
        assert k == k2 and np.array_equal(lab, lab2)


def test_close_to_a_high_mount_a_beam_top_is_not_a_worker_but_a_tall_persons_head_is() -> None:
    # From 2.75 m the lowest laser passes 2 m above the ground 2.6 m off: all that shows of a
    # person there is his head; the machine's boom top (0.6 m along, 2 m up) is no head.
    beam = Box(2.4, -1.1, 0.6, 0.3, 0.25, z0=1.95, kind='beam')
    tall = Box(-4.3, 1.0, 0.35, 0.3, 2.1, kind='worker')
    ex = Extractor(ExtractionConfig(ground=GroundConfig(sensor_height_m=2.75)))
    for i in range(3):
        pts, _ = revolution(Scene(sensor_height_m=2.75, boxes=[beam, tall]), seed=i)
        c = ex.process(pts, i * 100_000_000).candidates
        near = [np.hypot(c['x'] - b.x, c['y'] - b.y).argmin() for b in (beam, tall)]
        assert c['object_class'][near[0]] != contract.CLASS_WORKER
        assert c['object_class'][near[1]] == contract.CLASS_WORKER


def _machine_mount(on_machine: bool = True) -> ExtractionConfig:
    return ExtractionConfig(ground=GroundConfig(sensor_height_m=2.75),
                            machine=MachineConfig(on_machine=on_machine, arm_azimuth_deg=0.0,
                                                  arm_half_width_deg=30.0))


def _class_near(boxes: list[Box], at: Box, cfg: ExtractionConfig, revs: int = 3,
                sensor_height_m: float = 2.75) -> list[int]:
    ex = Extractor(cfg)
    out = []
    for i in range(revs):
        pts, _ = revolution(Scene(sensor_height_m=sensor_height_m, boxes=boxes), seed=i)
        c = ex.process(pts, i * 100_000_000).candidates
        d = np.hypot(c['x'] - at.x, c['y'] - at.y)
        out.append(int(c['object_class'][d.argmin()]) if d.size and d.min() < 0.6 else -1)
    return out


def test_a_person_whose_legs_the_machines_own_deck_hides_is_a_worker() -> None:
    # The deck behind a scanner on the machine (top 0.25 m under it, 0.7-1.3 m back) takes the
    # three lowest lasers: of a person 7 m behind only the head shows, on one ring.
    deck = Box(-1.0, 0.0, 0.6, 3.0, 0.9, z0=1.6, kind='deck')
    person = worker(-7.0, 0.0)
    W = contract.CLASS_WORKER
    assert _class_near([deck, person], person, _machine_mount()) == [W] * 3
    # The same head-high patch with the ground in view under it floats: a rope, an edge.
    patch = Box(-7.0, 0.0, 0.3, 0.3, 0.15, z0=1.55, kind='patch')
    assert W not in _class_near([patch], patch, _machine_mount())
    # From a fixed scanner a near object is no part of the mount: a piece seen past it (a truck
    # past the arm) keeps the open-ground rule.
    assert W not in _class_near([deck, person], person, _machine_mount(on_machine=False))


def test_a_crouching_person_under_only_the_lowest_laser_is_a_worker_a_floating_slab_not() -> None:
    # From 2.75 m the lowest laser is 0.82 m up 7.2 m away, the next 1.09 m: a crouching
    # person shows on the lowest alone.
    low = worker(0.0, 7.2, crouch=True)
    W = contract.CLASS_WORKER
    assert _class_near([low], low, _machine_mount()) == [W] * 3
    # A slab as high 11 m away, where the lasers under it see the ground, is not a person.
    slab = Box(0.0, 11.0, 0.4, 0.4, 0.15, z0=0.85, kind='slab')
    assert W not in _class_near([slab], slab, _machine_mount())


def test_from_a_low_scanner_a_far_crouching_person_hit_at_the_hips_is_a_worker() -> None:
    # From 1.3 m the lasers 15 m away pass 0.5 m and 1.04 m up: a crouching person (1.0 m)
    # shows on the lower alone, below the least worker height; his top lies below the next.
    cfg = ExtractionConfig(ground=GroundConfig(sensor_height_m=1.3))
    far = worker(0.0, 15.0, crouch=True)
    W = contract.CLASS_WORKER
    # ISO 16001's rule, 9 revolutions of 10 (one revolution's noise puts the hips' ring under
    # the least height: other)
    assert _class_near([far], far, cfg, revs=10, sensor_height_m=1.3).count(W) >= 9
    # Close by, where the next laser passes at 0.6 m, a box as low is not a person.
    low = Box(0.0, 8.0, 0.5, 0.5, 0.55, kind='box')
    assert W not in _class_near([low], low, cfg, sensor_height_m=1.3)


def test_next_to_a_low_scanner_a_crouching_persons_crown_is_a_worker_a_post_top_not() -> None:
    # 1.3 m from a 1.3 m-high scanner the lowest laser passes 0.95 m up: of a crouching person
    # it hits the crown alone; a rope post (1 m) there is as thin as it was.
    cfg = ExtractionConfig(ground=GroundConfig(sensor_height_m=1.3))
    low = worker(-1.3, 0.3, crouch=True)
    post = Box(0.3, -1.3, 0.06, 0.06, 1.0, kind='post')
    W = contract.CLASS_WORKER
    assert _class_near([low, post], low, cfg, sensor_height_m=1.3) == [W] * 3
    assert W not in _class_near([low, post], post, cfg, sensor_height_m=1.3)


def test_a_person_against_a_learned_cabin_wall_is_cut_out_of_it_and_a_worker() -> None:
    # A cabin 12 m off, a person 0.35 m in front of its wall: one voxel cluster with it. Once
    # the cabin is background (fixed scanner, after static_after_s) the person is cut out at
    # the step in range; in the first revolutions he is not.
    cabin = Box(12.6, 0.0, 0.8, 5.0, 2.6, kind='cabin')
    person = worker(11.85, 0.8)
    ex = Extractor(ExtractionConfig())
    W = contract.CLASS_WORKER

    def person_class(boxes: list[Box], i: int) -> int:
        pts, _ = revolution(Scene(boxes=boxes), seed=i)
        c = ex.process(pts, i * 100_000_000).candidates
        d = np.hypot(c['x'] - person.x, c['y'] - person.y)
        return int(c['object_class'][d.argmin()]) if d.size and d.min() < 0.5 else -1

    assert person_class([cabin, person], 0) != W  # merged with the wall
    ex.reset()
    for i in range(70):
        pts, _ = revolution(Scene(boxes=[cabin]), seed=i)
        ex.process(pts, i * 100_000_000)
    assert [person_class([cabin, person], i) for i in range(70, 73)] == [W] * 3


def test_from_a_fixed_scanner_a_bucket_hanging_over_open_ground_is_no_worker() -> None:
    # From 1.3 m, 10 m off, the lasers pass 0.43, 0.78 and 1.13 m up. A bucket hanging at
    # 0.6-1.2 m is hit on the upper two like a person's torso, but the lowest one, at his knees,
    # sees the ground 5 m behind it: nothing stands under it.
    cfg = ExtractionConfig(ground=GroundConfig(sensor_height_m=1.3))
    bucket = Box(10.0, 0.0, 0.7, 0.7, 0.6, z0=0.6, kind='bucket')
    person = worker(0.0, 10.0)
    W = contract.CLASS_WORKER
    assert W not in _class_near([bucket, person], bucket, cfg, sensor_height_m=1.3)
    assert _class_near([bucket, person], person, cfg, sensor_height_m=1.3) == [W] * 3
    # A person whose knees a low wall 2 m nearer hides is still one: what ends the laser in
    # front of him may hide legs.
    wall = Box(-8.0, 0.0, 0.3, 1.5, 0.5, kind='wall')
    behind = worker(-10.0, 0.0)
    assert _class_near([wall, behind], behind, cfg, sensor_height_m=1.3) == [W] * 3


def test_from_a_fixed_scanner_a_wide_bucket_reaching_into_a_pit_is_no_worker() -> None:
    # A pit 8-11 m off, 1.4 m deep, seen from 1.3 m: its floor is out of sight, the far wall
    # in it. A bucket 0.9 m wide reaching from 0.9 m above the rim to 0.5 m below it shows
    # below the ground round it, wider than a person; a person beside the pit is a worker.
    cfg = ExtractionConfig(ground=GroundConfig(sensor_height_m=1.3))
    pit = (8.0, 11.0, -1.5, 1.5, 1.4)
    bucket = Box(9.7, 0.0, 0.5, 0.9, 1.4, z0=-0.5, kind='bucket')
    person = worker(9.5, 3.0)
    W = contract.CLASS_WORKER
    ex = Extractor(cfg)
    got = {'bucket': [], 'person': []}
    for i in range(3):
        pts, _ = revolution(Scene(sensor_height_m=1.3, pit=pit, boxes=[bucket, person]), seed=i)
        c = ex.process(pts, i * 100_000_000).candidates
        for name, b in (('bucket', bucket), ('person', person)):
            d = np.hypot(c['x'] - b.x, c['y'] - b.y)
            got[name].append(int(c['object_class'][d.argmin()]) if d.size and d.min() < 0.6
                             else -1)
    assert W not in got['bucket'], got
    assert got['person'] == [W] * 3, got
