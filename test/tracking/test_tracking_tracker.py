"""The tracker keeps identities through crossings, misses, spikes and occlusion (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_cw_safety.contract import (
    CLASS_BUCKET,
    CLASS_OTHER,
    CLASS_STATIC,
    CLASS_VEHICLE,
    CLASS_WORKER,
    TRACK_KEYS,
    TRACK_STATUS_STOPPING,
)
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.tracking import (
    ASSOCIATION_NEAREST,
    LateCandidatesError,
    Tracker,
    TrackerConfig,
    candidates_to_odom,
)
from tracking_synthetic import candidates, stamp, to_sensor, yaw_pose


def _run(tracker: Tracker, frames: list[list[tuple]], start: int = 0) -> list[list]:
    return [tracker.update(candidates(rows), stamp(start + k)) for k, rows in enumerate(frames)]


def _walk(p0, v, k, dt=0.1):
    return (p0[0] + v[0] * k * dt, p0[1] + v[1] * k * dt)


def test_crossing_workers_keep_their_ids() -> None:
    tracker = Tracker()
    frames = []
    for k in range(80):
        a = _walk((-4.0, 0.0), (1.2, 0.0), k)
        b = _walk((0.0, -4.3), (0.0, 1.2), k)  # passes 0.3 m from a's path crossing point
        frames.append([a, b])
    out = _run(tracker, frames)
    first = {round(t.x): t.id for t in out[5]}
    ids_a = {min(out[k], key=lambda t: abs(t.y - 0.0) + abs(t.x - frames[k][0][0])).id
             for k in range(5, 80)}
    ids_b = {min(out[k], key=lambda t: abs(t.x - frames[k][1][0]) + abs(t.y - frames[k][1][1])).id
             for k in range(5, 80)}
    assert len(first) == 2
    assert len(ids_a) == 1 and len(ids_b) == 1 and ids_a != ids_b
    assert tracker.counters.tracks_born == 2


def test_a_split_detection_does_not_leave_a_duplicate_beside_the_worker() -> None:
    # Revolution 20 splits the walking worker into two fragments; the centroid then sits
    # 0.3 m aside (an arm, a carried board): nearer the fragment's new track than the
    # prediction of the worker's track, which must keep the detections all the same.
    frames = [[(0.1 * k, 0.0)] if k < 20 else
              [(0.1 * k, 0.0), (0.1 * k, 0.35)] if k == 20 else [(0.1 * k, 0.3)]
              for k in range(40)]
    for confirmed_first, duplicate in ((True, False), (False, True)):
        out = _run(Tracker(TrackerConfig(confirmed_first=confirmed_first)), frames)
        assert all(rev[0].id == 1 for rev in out[3:])
        assert any(rev[0].occluded or len(rev) > 1 for rev in out[20:]) == duplicate


def test_a_missed_detection_coasts_the_track_flagged_occluded() -> None:
    tracker = Tracker()
    frames = [[_walk((0.0, 5.0), (1.0, 0.0), k)] for k in range(30)]
    for k in (12, 13, 14):
        frames[k] = []
    out = _run(tracker, frames)
    assert {t.id for rev in out[3:] for t in rev} == {1}
    assert [out[k][0].occluded for k in (11, 12, 13, 14, 15)] == [False, True, True, True, False]
    # The coasted position is the interpolation of the walk, not the last seen one.
    assert abs(out[14][0].x - frames[11][0][0] - 0.3) < 0.1


def test_a_spike_neither_moves_the_track_nor_becomes_a_track() -> None:
    tracker = Tracker()
    frames = [[(3.0, 3.0)] for _ in range(40)]
    frames[20] = [(3.0, 3.0), (3.9, 3.0)]  # a split cluster next to the worker
    frames[25] = [(4.2, 3.0)]  # a jump no worker can make in 0.1 s
    out = _run(tracker, frames)
    assert all(len(rev) == 1 and rev[0].id == 1 for rev in out[3:])
    assert all(abs(rev[0].x - 3.0) < 0.1 for rev in out[3:])
    assert tracker.counters.spikes_rejected >= 1


def test_a_new_object_is_confirmed_after_m_of_n_detections_with_a_new_id() -> None:
    tracker = Tracker(TrackerConfig(confirm_hits=3, confirm_window=5))
    frames = [[(2.0, 0.0)] + ([(8.0, 1.0)] if k >= 10 else []) for k in range(20)]
    out = _run(tracker, frames)
    assert [len(rev) for rev in out[10:14]] == [1, 1, 2, 2]
    assert sorted(t.id for t in out[-1]) == [1, 2]
    assert all(t.confirmed for t in out[-1])


def test_a_lost_object_is_deleted_after_the_occlusion_hold() -> None:
    tracker = Tracker(TrackerConfig(occlusion_hold_s=3.0))
    frames = [[(2.0, 0.0)] if k < 10 else [] for k in range(60)]
    out = _run(tracker, frames)
    last_seen = 9
    alive = [k for k, rev in enumerate(out) if rev]
    assert alive[-1] == last_seen + 30  # 3.0 s of coasting at 10 Hz
    assert all(rev[0].occluded for rev in out[last_seen + 1:alive[-1] + 1])
    assert tracker.n_tracks == 0 and tracker.counters.tracks_deleted == 1


def test_worker_behind_a_truck_for_three_seconds_keeps_its_id() -> None:
    tracker = Tracker()
    frames = []
    for k in range(100):
        worker = _walk((-6.0, 8.0), (0.8, 0.0), k)
        truck = (0.0, 6.5, 3.0, CLASS_VEHICLE, 6.0)
        hidden = 30 <= k < 60  # 3 s behind the truck
        frames.append([truck] + ([] if hidden else [worker]))
    out = _run(tracker, frames)
    workers = [[t for t in rev if t.object_class == 'worker'] for rev in out]
    assert {t.id for rev in workers[5:] for t in rev} == {2}
    assert all(rev[0].occluded for rev in workers[30:60])
    reappeared = workers[61][0]
    assert not reappeared.occluded
    assert abs(reappeared.x - frames[61][1][0]) < 0.2


def test_a_coasting_track_walks_on_in_a_shadow_and_stops_in_view() -> None:
    # A worker walking at 1 m/s vanishes at x = -2: behind a truck (its shadow covers his
    # path) his track walks on; with nothing nearer in his azimuth he would be seen where the
    # walk leads, so he stopped out of sight (crouched, a pit) and the track stops after the
    # grace (0.3 s) for the extraction's own misses.
    def coasted(occluder: int | None, **kw) -> list:
        frames = []
        for k in range(50):
            rows = [_walk((-4.0, 8.0), (1.0, 0.0), k)] if k < 20 else []
            if occluder is not None:  # box x -2..2, y 3.5..7.5: azimuths 60-120 deg, 3.5 m
                rows.append((0.0, 5.5, 2.5, occluder, 4.0))
            frames.append(rows)
        out = _run(Tracker(TrackerConfig(**kw)), frames)
        return [next(t for t in rev if t.object_class == 'worker') for rev in out[20:45]]

    behind, in_view = coasted(CLASS_VEHICLE), coasted(None)
    assert all(t.occluded for t in behind + in_view)
    assert behind[-1].x > -2.0 + 2.0
    assert in_view[-1].x < -2.0 + 0.5
    assert in_view[-1].speed_mps == 0.0
    assert coasted(None, coast_shadow_test=False)[-1].x > -2.0 + 1.0
    # Behind a truck he walks on at his speed; behind something else (other people) the
    # coasted velocity decays (coast_velocity_decay_per_s).
    assert behind[-1].speed_mps > 0.9
    assert 0.2 < coasted(CLASS_OTHER)[-1].speed_mps < 0.6


def test_a_worker_below_the_lowest_laser_of_a_high_scanner_walks_on() -> None:
    # A scanner 3 m up (on a machine's cab): a worker walking towards it drops out of the
    # lowest laser (-15 deg) about 5 m away, nothing in front of him. He is out of sight, not
    # stopped: his track walks on.
    pose = np.eye(4)
    pose[2, 3] = 3.0

    def coasted(**kw) -> list:
        tracker = Tracker(TrackerConfig(**kw))
        out = []
        for k in range(75):
            x = 10.0 - 0.1 * k
            c = candidates([(x, 0.0)] if x >= 5.0 else [])
            for f in ('z', 'min_z', 'max_z', 'ground_z'):
                c[f] -= 3.0  # sensor frame: the ground 3 m below
            out.append(tracker.update(c, stamp(k), pose))
        return [rev[0] for rev in out[51:75]]

    seen = coasted()
    assert all(t.occluded for t in seen)
    assert seen[-1].x < 5.0 - 1.0
    assert coasted(coast_blind_elevation_deg=-90.0)[-1].x > 5.0 - 0.5


@pytest.mark.parametrize('klass', [CLASS_STATIC, CLASS_VEHICLE])
def test_a_coasting_worker_track_does_not_jump_onto_scenery(klass) -> None:
    # A worker walks behind a truck; 1 s later a fragment of the truck's corner (labelled
    # static or vehicle) shows 1.5 m from the coasted position. The worker track must not
    # take it: it would stay a worker there, on the truck, for seconds.
    def frames(corner_class):
        out = []
        for k in range(60):
            rows = [] if 20 <= k else [_walk((0.0, 0.0), (1.0, 0.0), k)]
            if k >= 30:
                rows.append((2.5, 1.5, 0.6, corner_class))
            out.append(rows)
        return out

    out = _run(Tracker(), frames(klass))
    worker = [[t for t in rev if t.id == 1] for rev in out]
    assert all(rev and rev[0].occluded for rev in worker[20:45])
    assert all(abs(rev[0].y) < 0.2 for rev in worker[20:45] if rev)
    assert all(t.object_class != 'worker' for rev in out[35:] for t in rev if t.id != 1)
    # A worker-labelled fragment there is a worker, and the coasting track may take it.
    out = _run(Tracker(), frames(CLASS_WORKER))
    assert any(abs(t.y - 1.5) < 0.2 for rev in out[30:40] for t in rev if t.id == 1)
    # Disabled, the coasting track takes the corner (the behaviour it replaces).
    out = _run(Tracker(TrackerConfig(coast_scenery_gate_m=10.0)), frames(klass))
    assert any(abs(t.y - 1.5) < 0.2 and t.object_class == 'worker'
               for rev in out[30:40] for t in rev if t.id == 1)


def test_a_coasting_worker_track_takes_a_scenery_label_close_to_its_prediction() -> None:
    # A worker stepping out beside a cabin wall is labelled static for a revolution: close
    # to where his track predicts him, his track still takes the detection.
    frames = [[_walk((0.0, 0.0), (1.0, 0.0), k)] for k in range(40)]
    frames[20] = []
    x, y = frames[21][0]
    frames[21] = [(x, y, 1.75, CLASS_STATIC)]
    out = _run(Tracker(), frames)
    assert not out[21][0].occluded and out[21][0].id == 1
    assert {t.id for rev in out[3:] for t in rev} == {1}


def test_status_follows_speed_with_hysteresis_and_height_for_sitting() -> None:
    tracker = Tracker()
    frames, x = [], 0.0
    for k in range(150):
        if k < 50:
            x += 0.12  # walking 1.2 m/s
        frames.append([(x, 2.0, 1.0 if k >= 100 else 1.75)])
    out = _run(tracker, frames)
    status = [rev[0].status for rev in out[3:]]
    assert set(status[10:45]) == {'moving'}
    assert set(status[65:95]) == {'stopping'}
    assert set(status[110:]) == {'sitting'}
    # Hysteresis: once moving, a single slow revolution does not flip the status back.
    changes = sum(a != b for a, b in zip(status, status[1:], strict=False))
    assert changes <= 4


def test_the_status_filter_follows_a_stop_sooner_and_leaves_the_tracks_alone() -> None:
    rng = np.random.default_rng(1)
    # Walks at 1 m/s, stops dead at revolution 40 (centroid jitter 3 cm).
    frames = [[(5.0 + 0.1 * min(k, 40) + rng.normal(0, 0.03), rng.normal(0, 0.03))]
              for k in range(80)]
    runs = {q: _run(Tracker(TrackerConfig(status_accel_std_mps2=q)), frames)
            for q in (2.0, 0.0)}
    stopped = {q: next(k for k in range(40, 80) if out[k][0].status == TRACK_STATUS_STOPPING)
               for q, out in runs.items()}
    assert stopped[2.0] <= 40 + 8 < stopped[0.0]  # within 0.8 s, before the tracking filter
    # Only the status differs: positions and velocities are the tracking filter's.
    for a, b in zip(runs[2.0][2:], runs[0.0][2:], strict=True):
        assert (a[0].x, a[0].y, a[0].vx, a[0].vy) == (b[0].x, b[0].y, b[0].vx, b[0].vy)


def test_class_is_the_vote_over_the_tracks_history() -> None:
    tracker = Tracker()
    frames = [[(5.0, 0.0, 1.7, CLASS_OTHER if k % 4 == 0 else CLASS_WORKER)] for k in range(40)]
    out = _run(tracker, frames)
    assert out[-1][0].object_class == 'worker'
    assert {rev[0].object_class for rev in out[8:]} == {'worker'}


def test_a_track_voted_other_is_a_worker_once_labelled_worker_in_most_recent_revolutions(
) -> None:
    # A worker seen only in part for 4 s (labelled other), then whole (labelled worker).
    frames = [[(5.0, 0.0, 1.0, CLASS_OTHER if k < 40 else CLASS_WORKER)] for k in range(60)]
    out = _run(Tracker(), frames)
    classes = [rev[0].object_class if rev else None for rev in out]
    assert set(classes[5:40]) == {'other'}
    # 8 of the last 10 worker: a worker at revolution 47, not after 40 more (the vote).
    assert classes.index('worker') == 47 and set(classes[47:]) == {'worker'}
    out = _run(Tracker(TrackerConfig(worker_recent_hits=0)), frames)
    assert {rev[0].object_class for rev in out[40:]} == {'other'}
    # A part labelled worker now and then (3 of 10) stays what its history says.
    frames = [[(5.0, 0.0, 1.0, CLASS_WORKER if k % 10 < 3 else CLASS_OTHER)] for k in range(60)]
    assert {rev[0].object_class for rev in _run(Tracker(), frames)[10:]} == {'other'}


def test_track_values_carry_exactly_the_contract_keys() -> None:
    tracker = Tracker()
    out = _run(tracker, [[(1.0, 2.0)]] * 5)
    values = out[-1][0].values()
    assert tuple(values) == TRACK_KEYS
    assert values['class'] == 'worker' and values['confirmed'] is True
    assert values['age_s'] == pytest.approx(0.4)


def test_nan_candidates_are_dropped_and_counted() -> None:
    tracker = Tracker()
    _run(tracker, [[(1.0, 1.0)]] * 4)
    tracker.update(candidates([(math.nan, 1.0), (1.0, 1.0)]), stamp(4))
    assert tracker.counters.nan_dropped == 1
    assert [t.id for t in tracker.tracks()] == [1]


def test_late_candidates_are_refused_and_a_replay_restart_resets() -> None:
    tracker = Tracker(TrackerConfig(max_backwards_s=1.0))
    _run(tracker, [[(1.0, 1.0)]] * 10)
    with pytest.raises(LateCandidatesError, match='before the last update'):
        tracker.update(candidates([(1.0, 1.0)]), stamp(9))
    with pytest.raises(LateCandidatesError):
        tracker.update(candidates([(1.0, 1.0)]), stamp(5))
    assert tracker.counters.late_dropped == 2
    out = tracker.update(candidates([(1.0, 1.0)]), stamp(-100))  # 11 s back: a new replay
    assert out == [] and tracker.counters.resets_backwards == 1
    out = _run(tracker, [[(1.0, 1.0)]] * 3, start=-99)
    assert [t.id for t in out[-1]] == [2]  # ids are never reused


def test_pose_compensation_keeps_a_still_worker_still_on_a_swinging_scanner() -> None:
    swing = math.radians(30.0)  # 30 deg/s swing
    worker = np.array([[10.0, 0.0]])
    results = {}
    for compensated in (True, False):
        tracker = Tracker()
        out = []
        for k in range(60):
            pose = yaw_pose(swing * k * 0.1)
            xy = to_sensor(worker, pose)[0]
            dets = candidates([(xy[0], xy[1])])
            out.append(tracker.update(dets, stamp(k), pose if compensated else None))
        results[compensated] = out
    comp = results[True]
    assert {t.id for rev in comp[3:] for t in rev} == {1}
    assert all(abs(rev[0].x - 10.0) < 0.05 and abs(rev[0].y) < 0.05 for rev in comp[3:])
    assert {rev[0].status for rev in comp[10:]} == {'stopping'}
    # Without odometry the same worker appears to run at 5 m/s around the scanner.
    raw = results[False]
    assert any(t.status == 'moving' for rev in raw[10:] for t in rev) or \
        len({t.id for rev in raw for t in rev}) > 1


def test_nearest_cluster_baseline_tracks_separated_workers() -> None:
    tracker = Tracker(TrackerConfig(association=ASSOCIATION_NEAREST))
    frames = [[_walk((0.0, 0.0), (1.0, 0.0), k), _walk((0.0, 5.0), (-1.0, 0.0), k)]
              for k in range(40)]
    out = _run(tracker, frames)
    assert {t.id for rev in out[3:] for t in rev} == {1, 2}


def test_bucket_may_move_faster_than_a_worker_without_being_a_spike() -> None:
    tracker = Tracker()
    # Bucket tip 6 m from the pivot at 40 deg/s: 4.2 m/s.
    frames = []
    for k in range(40):
        a = math.radians(40.0) * k * 0.1
        frames.append([(6.0 * math.cos(a), 6.0 * math.sin(a), 1.0, CLASS_BUCKET, 1.0)])
    out = _run(tracker, frames)
    assert {t.id for rev in out[3:] for t in rev} == {1}
    assert out[-1][0].status == 'moving'


def test_candidates_to_odom_moves_centroid_and_box() -> None:
    dets = candidates([(2.0, 0.0, 1.8, CLASS_WORKER, 0.4)])
    pose = yaw_pose(math.pi / 2, tx=1.0, ty=0.5)
    out = candidates_to_odom(dets, pose)
    assert (out['x'][0], out['y'][0]) == pytest.approx((1.0, 2.5))
    assert (out['min_x'][0], out['max_x'][0]) == pytest.approx((0.8, 1.2))
    assert (out['min_y'][0], out['max_y'][0]) == pytest.approx((2.3, 2.7))
    assert out['height_m'][0] == pytest.approx(1.8)


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'confirm_hits': 6, 'confirm_window': 5}, 'confirm_hits'),
    ({'worker_recent_hits': 11, 'worker_recent_window': 10}, 'worker_recent_hits'),
    ({'stopping_speed_mps': 0.9}, 'stopping_speed_mps'),
    ({'association': 'magic'}, 'association: must be one of'),
    ({'occlusion_hold_s': -1.0}, 'occlusion_hold_s'),
])
def test_invalid_tracker_config_names_the_field(kwargs, match) -> None:
    with pytest.raises(ConfigError, match=match):
        TrackerConfig(**kwargs)


def test_the_byte_table_popcount_counts_every_bit_of_the_history_masks() -> None:
    # The numpy < 2 fallback of np.bitwise_count (Debian's python3-numpy in a colcon build).
    from ros_cw_safety.tracking.tracker import popcount_table
    rng = np.random.default_rng(5)
    masks = np.concatenate([rng.integers(0, 2**62, 200, dtype=np.int64),
                            np.array([0, 1, 2**62, 2**63 - 1], dtype=np.int64)])
    want = np.array([bin(int(v)).count('1') for v in masks])
    assert np.array_equal(popcount_table(masks), want)
    assert np.array_equal(popcount_table(masks.reshape(4, -1)), want.reshape(4, -1))
    assert int(popcount_table(np.int64(0b1011))) == 3
