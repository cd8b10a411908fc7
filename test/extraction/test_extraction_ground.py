"""Ground of analytic scenes with truth, and the edge cases of a revolution."""

from __future__ import annotations

import numpy as np
import pytest
from extraction_scenes import Box, Scene, revolution, worker
from ros_cw_safety import contract
from ros_cw_safety import points as P
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.extraction import ExtractionConfig, Extractor
from ros_cw_safety.extraction.config import GroundConfig, MachineConfig
from ros_cw_safety.extraction.range_image import project, record_image

BOXES = [worker(5, 2), worker(10, -3), worker(8, 8, crouch=True),
         Box(20, -10, 2.5, 6, 3, 0.3, kind='truck'), Box(12, 0, 0.3, 0.3, 0.7, kind='cone')]


def _ground_pr(scene: Scene, n: int = 3) -> tuple[float, float, Extractor]:
    ex = Extractor()
    tp = fp = fn = 0
    for i in range(n):
        pts, truth = revolution(scene, seed=i)
        res = ex.process(pts, i * 100_000_000)
        g = res.label == P.LABEL_GROUND
        t = truth == 0
        tp += np.count_nonzero(g & t)
        fp += np.count_nonzero(g & ~t)
        fn += np.count_nonzero(~g & t)
    return tp / (tp + fp), tp / (tp + fn), ex


def test_ground_precision_and_recall_exceed_098_on_flat_ground() -> None:
    precision, recall, ex = _ground_pr(Scene(boxes=BOXES))
    assert precision >= 0.98 and recall >= 0.98, (precision, recall)
    assert ex.ground.plane.tilt_deg < 0.5
    assert abs(ex.ground.plane.d - 2.0) < 0.03


def test_ground_precision_and_recall_exceed_095_with_a_ramp_and_a_pit() -> None:
    scene = Scene(boxes=BOXES, ramp=(15, 30, -40, 0, 12), pit=(6, 12, 8, 16, 1.5))
    precision, recall, _ = _ground_pr(scene)
    assert precision >= 0.95 and recall >= 0.95, (precision, recall)


def test_the_feet_of_hoarding_and_cabins_seen_across_the_ground_are_not_ground() -> None:
    # From a 2.75 m machine roof each ring meets a wall 20 m off anywhere up to a ring spacing
    # (0.7 m) above the ground: a line of low points on flat ground in front of it.
    walls = [Box(0, -19, 40, 0.1, 2.0, kind='wall'), Box(20.5, 0, 0.1, 40, 2.0, kind='wall'),
             Box(-12, 6, 6, 2.5, 2.6, kind='cabin')]
    scene = Scene(sensor_height_m=2.75, boxes=walls + [worker(6, 2), worker(-5, -4)])
    ex = Extractor(ExtractionConfig(ground=GroundConfig(sensor_height_m=2.75)))
    tp = fp = fn = low_ground = low = 0
    for i in range(3):
        pts, truth = revolution(scene, seed=i)
        res = ex.process(pts, i * 100_000_000)
        g = res.label == P.LABEL_GROUND
        t = truth == 0
        tp += np.count_nonzero(g & t)
        fp += np.count_nonzero(g & ~t)
        fn += np.count_nonzero(~g & t)
        wall_low = (truth >= 1) & (truth <= 3) & (res.ground.height_m < 0.45)
        low += np.count_nonzero(wall_low)
        low_ground += np.count_nonzero(wall_low & g)
    assert tp / (tp + fp) >= 0.98 and tp / (tp + fn) >= 0.98, (tp, fp, fn)
    # Only the lowest few centimetres of a wall are level with the ground before it.
    assert low > 300 and low_ground <= 0.2 * low, (low_ground, low)


def test_the_range_image_holds_the_seven_dimensional_record() -> None:
    pts, _ = revolution(Scene(), seed=0)
    xyz = np.stack([pts['x'], pts['y'], pts['z']], axis=1)
    ri = project(xyz, pts['intensity'], pts['ring'], azimuth_resolution_deg=0.2,
                 min_range_m=0.5, max_range_m=100.0, scene=7)
    img = record_image(ri, xyz, pts['intensity'])
    assert img.shape == (16, 1800, 7)
    have = ri.index >= 0
    # Range noise moves a few points into a neighbouring column's pixel; nearly all have one.
    assert np.count_nonzero(have) >= 0.97 * np.count_nonzero(ri.valid)
    rows = np.nonzero(have)[0]
    assert np.all(img[have, 5] == rows) and np.all(img[have, 6] == 7)
    az = np.degrees(img[have, 4]) % 360.0
    cols = np.nonzero(have)[1]
    assert np.all(np.abs(az - cols * 0.2) < 0.2 + 1e-3)


def test_an_empty_revolution_gives_no_candidates() -> None:
    res = Extractor().process(P.empty_points(0), 0)
    assert res.candidates.size == 0 and res.label.size == 0
    assert res.candidates.dtype == contract.CANDIDATE_DTYPE
    assert set(res.timings_ms) >= {'range_image', 'ground', 'clustering', 'classify', 'total'}


def test_an_all_ground_revolution_is_labelled_ground_with_no_candidates() -> None:
    pts, _ = revolution(Scene(), seed=1)
    res = Extractor().process(pts, 0)
    assert np.mean(res.label == P.LABEL_GROUND) > 0.995
    assert res.candidates.size == 0


def test_nan_and_inf_points_are_counted_labelled_noise_and_do_not_disturb_the_rest() -> None:
    pts, truth = revolution(Scene(boxes=BOXES), seed=2)
    bad = np.arange(0, pts.shape[0], 50)
    pts['x'][bad[::2]] = np.nan
    pts['z'][bad[1::2]] = np.inf
    res = Extractor().process(pts, 0)
    assert res.n_bad == bad.size
    assert np.all(res.label[bad] == P.LABEL_NOISE)
    assert np.all(res.cluster_id[bad] == -1)
    workers = res.candidates[res.candidates['object_class'] == contract.CLASS_WORKER]
    assert workers.size >= 2


def test_a_single_huge_cluster_is_one_candidate_not_a_worker() -> None:
    wall = Box(15, 0, 1.0, 30.0, 4.0, kind='wall')
    pts, truth = revolution(Scene(boxes=[wall]), seed=3)
    res = Extractor().process(pts, 0)
    on_wall = res.cluster_id[truth == 1]
    ids, counts = np.unique(on_wall[on_wall >= 0], return_counts=True)
    assert counts.max() >= 0.8 * on_wall.size, (ids, counts, on_wall.size)
    big = res.candidates[res.candidates['id'] == ids[np.argmax(counts)]]
    assert big['object_class'][0] in (contract.CLASS_VEHICLE, contract.CLASS_OTHER)


def test_invalid_extraction_settings_are_refused_by_name() -> None:
    with pytest.raises(ConfigError, match='reach_max_m'):
        MachineConfig(reach_min_m=5.0, reach_max_m=4.0)
    with pytest.raises(ConfigError, match='radial_edges_m'):
        GroundConfig(radial_edges_m=(0.0, 5.0, 3.0))
    assert ExtractionConfig().ground.sensor_height_m == 2.0


@pytest.mark.parametrize('edges', [GroundConfig().radial_edges_m,
                                   (0.0, 1.3, 2.7, 5.1, 9.9, 20.0, 45.0)])
def test_polar_cells_are_the_rings_of_the_edges_at_and_beside_every_edge(edges) -> None:
    # The ring look-up table (one gather for edges on a power-of-two grid, as the defaults'
    # 0.5 m, corrected by a comparison otherwise) against a search of the edges.
    from ros_cw_safety.extraction.ground import PolarGrid

    grid = PolarGrid(edges, 90)
    e = np.asarray(edges, dtype=np.float32)
    rng = np.random.default_rng(0)
    r = np.concatenate([rng.random(20000) * 1.2 * e[-1], e, np.nextafter(e, -1.0),
                        np.nextafter(e, np.inf), [0.0, 1e9]]).astype(np.float32)
    r = np.abs(r)
    az = (rng.random(r.size) * 2.0 - 1.0) * np.pi
    for rr, aa in ((r, az.astype(np.float32)), (r.astype(np.float64), az)):
        cell = grid.cells(rr, aa)
        # The edges as the grid holds them (float32).
        ring = np.clip(np.searchsorted(e.astype(rr.dtype), rr, side='right') - 1, 0,
                       grid.rings - 1)
        assert cell.dtype == np.int64
        np.testing.assert_array_equal(cell // grid.sectors, ring)
        assert np.all((cell % grid.sectors >= 0) & (cell % grid.sectors < grid.sectors))


def test_the_closed_form_plane_normal_is_the_least_spread_direction() -> None:
    # The major plane's refit takes the scatter matrix's smallest eigenvector in closed form:
    # the same direction as LAPACK's (to rounding) on planes of any tilt and noise, and no
    # answer (the caller falls back to eigh) where the smallest spread is not unique.
    from ros_cw_safety.extraction.ground import _least_spread_normal

    rng = np.random.default_rng(3)
    for noise in (0.001, 0.03, 0.3):
        for _ in range(50):
            n = rng.normal(size=3)
            n[2] = abs(n[2]) + 0.5
            n /= np.linalg.norm(n)
            pts = rng.uniform(-30.0, 30.0, (400, 3))
            pts -= np.outer(pts @ n - rng.normal(0.0, noise, 400), n)
            q = (pts - pts.mean(axis=0)).T
            s = q @ q.T
            got = _least_spread_normal(s)
            want = np.linalg.eigh(s)[1][:, 0]
            assert got is not None
            assert abs(np.linalg.norm(got) - 1.0) < 1e-12
            assert abs(abs(got @ want) - 1.0) < 1e-12
    assert _least_spread_normal(np.eye(3)) is None  # a ball: every direction
    assert _least_spread_normal(np.diag([5.0, 1.0, 1.0])) is None  # a rod: any across it


def test_a_lone_far_return_changes_nothing_of_the_ground_nearer() -> None:
    # The cell-level work stops a ring beyond the farthest point; one return far off (high up,
    # out of the plane band, in a pixel of its own) makes it run over the whole grid instead.
    from ros_cw_safety.extraction.ground import GroundEstimator

    pts, _ = revolution(Scene(boxes=BOXES), seed=4)
    far = np.zeros(1, dtype=pts.dtype)
    far['x'], far['z'], far['ring'] = 95.0, 3.0, 15
    both = np.concatenate([pts, far])
    cfg = GroundConfig()
    # The plane fit's subset stride is the same for both (n // (4 * sample points)).
    per = 4 * cfg.ransac_sample_points
    assert pts.shape[0] // per == both.shape[0] // per
    out = []
    for p in (pts, both):
        xyz = np.stack([p['x'], p['y'], p['z']], axis=1)
        ri = project(xyz, p['intensity'], p['ring'], azimuth_resolution_deg=0.2,
                     min_range_m=0.8, max_range_m=100.0)
        out.append(GroundEstimator(cfg).estimate(xyz, ri))
    near, full = out
    n = pts.shape[0]
    assert full.cell[n] // GroundEstimator(cfg).grid.sectors == 27
    assert near.plane.d == full.plane.d and np.array_equal(near.plane.normal, full.plane.normal)
    for name in ('is_ground', 'noise', 'vertical', 'height_m', 'above_ground_m'):
        np.testing.assert_array_equal(getattr(near, name), getattr(full, name)[:n], name)
    np.testing.assert_array_equal(near.cell_ground_m, full.cell_ground_m)
    assert near.n_ground_cells == full.n_ground_cells > 0


def test_people_standing_in_a_pit_seen_over_its_near_edge_are_not_ground() -> None:
    # A fixed scanner 1.3 m high at a site's edge, a 1.4 m deep pit 6.5-9.5 m off: the lasers
    # that pass over its near edge meet the legs of a person in it below the ground they
    # crossed, often one ring of single returns, level with the pit's side wall there.
    pit = (6.5, 9.5, -2.0, 0.4, 1.4)
    people = [worker(7.4, -1.6), worker(8.0, -0.4, yaw=0.5), worker(4.0, 3.0),
              worker(-7.0, -1.0)]
    scene = Scene(sensor_height_m=1.3, pit=pit, boxes=people)
    ex = Extractor(ExtractionConfig(ground=GroundConfig(sensor_height_m=1.3)))
    tp = fp = fn = 0
    on_person = np.zeros(len(people), dtype=int)
    as_ground = np.zeros(len(people), dtype=int)
    for i in range(3):
        pts, truth = revolution(scene, seed=i)
        g = ex.process(pts, i * 100_000_000).label == P.LABEL_GROUND
        t = truth == 0
        tp += np.count_nonzero(g & t)
        fp += np.count_nonzero(g & ~t)
        fn += np.count_nonzero(~g & t)
        for k in range(len(people)):
            on_person[k] += np.count_nonzero(truth == k + 1)
            as_ground[k] += np.count_nonzero((truth == k + 1) & g)
    assert tp / (tp + fp) >= 0.98 and tp / (tp + fn) >= 0.98, (tp, fp, fn)
    assert np.all(on_person[:2] >= 60), on_person
    # Before: 24 of 124 and 13 of 159 points of the two in the pit were ground.
    assert np.all(as_ground <= 0.02 * on_person), (as_ground, on_person)
