"""Scan-time compensation of candidates and re-identification of lost workers (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_cw_safety.contract import CLASS_OTHER, CLASS_STATIC, CLASS_WORKER
from ros_cw_safety.tracking import Tracker, TrackerConfig
from ros_cw_safety.tracking.tracker import scan_fraction, scan_time_poses
from tracking_synthetic import candidates, stamp, to_sensor, yaw_pose

SWING_RAD_S = math.radians(30.0)
REV_S = 0.1


def test_scan_fraction_follows_the_clockwise_vlp16_azimuth_from_the_cut() -> None:
    # decoder: y = -r sin(azimuth): azimuth 90 deg is -y, a quarter revolution after the cut.
    x = np.array([1.0, 0.0, -1.0, 0.0])
    y = np.array([0.0, -1.0, 0.0, 1.0])
    assert scan_fraction(x, y) == pytest.approx([0.0, 0.25, 0.5, 0.75])
    assert scan_fraction(np.array([0.0]), np.array([-1.0]), 90.0) == pytest.approx([0.0])


def test_scan_time_poses_integrate_the_twist() -> None:
    twist = np.array([1.0, 0.0, 0.0, 0.0, 0.0, SWING_RAD_S])
    poses = scan_time_poses(np.eye(4), twist, np.array([0.0, 0.05]))
    assert poses[0] == pytest.approx(np.eye(4))
    assert math.atan2(poses[1][1, 0], poses[1][0, 0]) == pytest.approx(SWING_RAD_S * 0.05)
    assert poses[1][0, 3] == pytest.approx(0.05)


def _swinging_scan(worker_odom: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The still worker as a swinging scanner sees it: in the sensor frame at its scan time."""
    pose = yaw_pose(SWING_RAD_S * k * REV_S)
    # Fixed point: the sensor pose when the rotor points at the worker.
    seen = to_sensor(worker_odom[None], pose)[0]
    for _ in range(5):
        u = float(scan_fraction(seen[:1], seen[1:])[0])
        seen = to_sensor(worker_odom[None], yaw_pose(SWING_RAD_S * (k * REV_S + u * REV_S)))[0]
    return candidates([(seen[0], seen[1])]), pose


@pytest.mark.parametrize('compensate', [True, False])
def test_a_still_worker_behind_a_swinging_scanner_stays_put_only_with_compensation(
        compensate: bool) -> None:
    worker = np.array([-10.0, 0.5])  # half a revolution after the cut
    twist = np.array([0.0, 0.0, 0.0, 0.0, 0.0, SWING_RAD_S])
    tracker = Tracker(TrackerConfig(compensate_scan_time=compensate))
    for k in range(20):
        cands, pose = _swinging_scan(worker, k)
        tracks = tracker.update(cands, stamp(k), pose, twist)
    (t,) = tracks
    err = math.hypot(t.x - worker[0], t.y - worker[1])
    # Without compensation the worker is off by 10 m x 30 deg/s x (its scan fraction, 0.66
    # once the scanner has turned 57 deg) x 0.1 s = 0.35 m.
    if compensate:
        assert err < 0.02
    else:
        assert err == pytest.approx(0.35, abs=0.03)


def _walk(tracker: Tracker, xy: tuple[float, float], k0: int, n: int) -> list:
    out = []
    for k in range(k0, k0 + n):
        out = tracker.update(candidates([xy]), stamp(k), np.eye(4))
    return out


def test_a_worker_hidden_longer_than_the_hold_gets_the_old_id_back_nearby() -> None:
    tracker = Tracker(TrackerConfig(occlusion_hold_s=3.0))
    (first,) = _walk(tracker, (5.0, 0.0), 0, 10)
    for k in range(10, 110):  # hidden for 10 s: deleted after 3 s
        assert all(t.occluded for t in tracker.update(candidates([]), stamp(k), np.eye(4)))
    assert tracker.tracks() == []
    (back,) = _walk(tracker, (7.0, 0.5), 110, 5)
    assert back.id == first.id and tracker.counters.reidentified == 1


def test_a_new_worker_beyond_walking_reach_gets_a_new_id_and_reid_can_be_disabled() -> None:
    for cfg, far in ((TrackerConfig(occlusion_hold_s=3.0), (25.0, 0.0)),
                     (TrackerConfig(occlusion_hold_s=3.0, reid_window_s=0.0), (6.0, 0.0))):
        tracker = Tracker(cfg)
        (first,) = _walk(tracker, (5.0, 0.0), 0, 10)
        for k in range(10, 60):
            tracker.update(candidates([]), stamp(k), np.eye(4))
        (other,) = _walk(tracker, far, 60, 5)
        assert other.id != first.id


def _hide(tracker: Tracker, k0: int, n: int) -> None:
    for k in range(k0, k0 + n):
        tracker.update(candidates([]), stamp(k), np.eye(4))


def test_a_machine_part_briefly_labelled_worker_gives_a_lost_workers_id_back() -> None:
    tracker = Tracker(TrackerConfig(occlusion_hold_s=3.0, reid_probation_s=2.0))
    (first,) = _walk(tracker, (5.0, 0.0), 0, 10)
    _hide(tracker, 10, 50)  # deleted after 3 s, kept for re-identification
    # A part labelled worker for its first revolutions takes the id, then votes static.
    for k in range(60, 75):
        klass = CLASS_WORKER if k < 63 else CLASS_STATIC
        out = tracker.update(candidates([(6.0, 1.0, 1.2, klass)]), stamp(k), np.eye(4))
        if k == 62:  # confirmed (3 of 5) as a worker
            assert [(t.id, t.object_class) for t in out] == [(first.id, 'worker')]
    (part,) = out
    assert part.object_class == 'static' and part.id != first.id
    assert tracker.counters.reid_undone == 1
    # The worker comes back later and still gets its id.
    rows = [(6.0, 1.0, 1.2, CLASS_STATIC), (4.0, -1.0)]
    for k in range(75, 80):
        out = {t.object_class: t for t in tracker.update(candidates(rows), stamp(k), np.eye(4))}
    assert out['worker'].id == first.id


def test_a_track_that_turns_worker_after_confirmation_is_reidentified() -> None:
    # A crouching worker is first labelled other; the id comes back when the vote turns.
    tracker = Tracker(TrackerConfig(occlusion_hold_s=3.0))
    (first,) = _walk(tracker, (5.0, 0.0), 0, 10)
    _hide(tracker, 10, 50)
    for k in range(60, 66):
        out = tracker.update(candidates([(5.5, 0.5, 1.0, CLASS_OTHER)]), stamp(k), np.eye(4))
    (t,) = out
    assert t.object_class == 'other' and t.id != first.id
    for k in range(66, 80):
        (t,) = tracker.update(candidates([(5.5, 0.5, 1.7)]), stamp(k), np.eye(4))
    assert t.object_class == 'worker' and t.id == first.id


def test_a_reidentified_worker_who_crouches_in_probation_gets_the_id_again_standing() -> None:
    tracker = Tracker(TrackerConfig(occlusion_hold_s=3.0, reid_probation_s=2.0))
    (first,) = _walk(tracker, (5.0, 0.0), 0, 10)
    _hide(tracker, 10, 50)
    (back,) = _walk(tracker, (5.5, 0.5), 60, 5)
    assert back.id == first.id
    # He crouches within the probation (voted other): the id waits again ...
    for k in range(65, 80):
        (t,) = tracker.update(candidates([(5.5, 0.5, 1.0, CLASS_OTHER)]), stamp(k), np.eye(4))
    assert t.object_class == 'other' and t.id != first.id
    assert tracker.counters.reid_undone == 1
    # ... and is his once he stands up on the same track.
    for k in range(80, 95):
        (t,) = tracker.update(candidates([(5.5, 0.5, 1.7)]), stamp(k), np.eye(4))
    assert t.object_class == 'worker' and t.id == first.id


def test_a_track_whose_reidentification_was_undone_gets_the_same_id_again_first() -> None:
    # Two workers lost; the track that took (and gave back) a's id, nearer b's last place
    # when it stands up, takes a's id again, not b's.
    tracker = Tracker(TrackerConfig(occlusion_hold_s=3.0, reid_probation_s=2.0,
                                    reid_max_m=8.0))
    for k in range(10):
        out = tracker.update(candidates([(0.0, 0.0), (6.0, 0.0)]), stamp(k), np.eye(4))
    ids = {round(t.x): t.id for t in out}
    _hide(tracker, 10, 50)
    (back,) = _walk(tracker, (1.0, 0.0), 60, 5)
    assert back.id == ids[0]
    rows = []
    for k in range(65, 120):  # crouches (other) and shuffles over towards b's last place
        x = 1.0 + min(k - 65, 25) * 0.1
        rows = [(x, 0.0, 1.0 if k < 100 else 1.7, CLASS_OTHER if k < 100 else CLASS_WORKER)]
        (t,) = tracker.update(candidates(rows), stamp(k), np.eye(4))
        if k == 99:
            assert t.id not in ids.values()
    assert t.object_class == 'worker' and t.id == ids[0]


def test_reidentification_takes_the_worker_who_walked_the_least_fraction_of_his_bound() -> None:
    # Worker a is lost at (0, 0), worker b 4 s later at (9, 0); 7.6 s after a was last seen a
    # worker turns up at (4.6, 0): nearer b (4.4 m in 3.6 s, 0.69 of the bound) but an
    # easier walk for a (4.6 m in 7.6 s, 0.37).
    tracker = Tracker(TrackerConfig(occlusion_hold_s=3.0, reid_max_m=8.0))
    ids = {}
    for k in range(90):
        rows = ([(0.0, 0.0)] if k < 10 else []) + ([(9.0, 0.0)] if k < 50 else [])
        if k >= 85:
            rows.append((4.6, 0.0))
        out = tracker.update(candidates(rows), stamp(k), np.eye(4))
        if k == 9:
            ids = {round(t.x): t.id for t in out}
    (back,) = out
    assert back.id == ids[0] and back.id != ids[9]


def test_reidentification_reach_grows_with_the_gap_up_to_a_limit() -> None:
    # Hidden 20 s: walking could have taken the worker 21 m away, but only 8 m is looked at.
    for far, same in (((15.0, 0.0), False), ((11.0, 3.0), True)):
        tracker = Tracker(TrackerConfig(occlusion_hold_s=3.0, reid_speed_mps=1.0,
                                        reid_max_m=8.0))
        (first,) = _walk(tracker, (5.0, 0.0), 0, 10)
        _hide(tracker, 10, 200)
        (back,) = _walk(tracker, far, 210, 5)
        assert (back.id == first.id) == same
