"""The scorecard is right: perfect input scores perfectly, known errors cost what they should."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_cw_safety import contract as c
from ros_cw_safety.evaluation import scorecard as sc

T0 = 1_700_000_000_000_000_000
PERIOD = 100_000_000
ALL_NODES = ['extraction', 'odometry', 'tracker', 'identity_fusion', 'geofence']


def _worker_path(k: int, t: float) -> tuple[float, float]:
    """Worker k walks along x at 1 m/s; worker 0 crosses the motion area (|x| < 2) mid-run."""
    if k == 0:
        return -8.0 + 1.0 * t, 1.0
    return 5.0 + 3.0 * k, -4.0 + 0.5 * t


def make_truth(n_revs: int = 160, n_workers: int = 2, swing: bool = False,
               dropout: tuple[int, int] | None = None, untagged: bool = False) -> sc.Truth:
    """Synthetic ground truth: workers on straight paths, sensor fixed or swinging."""
    revs = []
    for r in range(n_revs):
        t = r * PERIOD / 1e9
        yaw = 0.3 * t if swing else 0.2
        pose = {'x': 2.0, 'y': -1.0, 'z': 1.3, 'yaw': yaw, 'pitch': 0.0, 'roll': 0.0}
        objs = []
        for k in range(n_workers):
            x, y = _worker_path(k, t)
            tagged = not (untagged and k == n_workers - 1)
            objs.append({
                'object_id': f'worker_{k}', 'class': 'worker', 'x_m': x + 2.0, 'y_m': y - 1.0,
                'z_m': 0.9, 'yaw_rad': 0.0, 'size_x_m': 0.5, 'size_y_m': 0.5, 'size_z_m': 1.75,
                'posture': 'standing', 'moving': True, 'zone': 'outdoor',
                'in_motion_area': k == 0 and abs(x) < 2.0,
                'beacon': f'uuid/100/{k + 1}' if tagged else None,
                'worker_id': f'w{k + 1}' if tagged else None, 'visible': True, 'n_points': 80,
            })
        objs.append({'object_id': 'cone_0', 'class': 'cone', 'x_m': 0.0, 'y_m': 6.0, 'z_m': 0.3,
                     'visible': True, 'n_points': 10})
        revs.append({'stamp_ns': T0 + r * PERIOD, 'sensor_pose': pose,
                     'machine': {'x': 2.0, 'y': -1.0, 'operating': True}, 'objects': objs})
    events = []
    if dropout:
        events.append({'event': 'lidar_dropout', 'start_ns': T0 + dropout[0] * PERIOD,
                       'end_ns': T0 + dropout[1] * PERIOD})
    events.append({'event': 'activity', 'kind': 'near_machine',
                   'start_ns': T0 + 60 * PERIOD, 'object_id': 'worker_0'})
    return sc.Truth(revs, events)


def perfect_recording(truth: sc.Truth, *, shift_m: float = 0.0, swap_at: int | None = None,
                      swap_identity: bool = False, alert_delay_revs: int = 0,
                      alerts: bool = True, extra_danger: bool = False,
                      odom_yaw_error: float = 0.0) -> sc.Recording:
    """The graph's outputs computed from the truth itself (optionally with known errors)."""
    rec = sc.Recording(nodes=list(ALL_NODES), cpu_s={'extraction': 0.5, 'tracker': 0.1})
    origin = truth.revolutions[0]['sensor_pose']
    dropouts = [(e['start_ns'], e['end_ns']) for e in truth.events_of('lidar_dropout')]
    for r, rev in enumerate(truth.revolutions):
        stamp = rev['stamp_ns']
        if any(s <= stamp < e for s, e in dropouts):
            if alerts:
                rec.add(sc.T_ALERTS, stamp, stamp + 150_000_000, [
                    {'name': c.OVERALL_STATUS_NAME, 'level': 'FAULT', 'protection': 'degraded'}])
            continue
        recv = stamp + PERIOD + 20_000_000
        ws = [o for o in rev['objects'] if o['class'] == 'worker']
        site = np.array([[o['x_m'], o['y_m'], o['z_m']] for o in ws])
        r_s, t_s = sc._pose_rt(rev['sensor_pose'])
        in_sensor = (site - t_s) @ r_s
        rec.add(sc.T_CANDIDATES, stamp, recv, [
            {'id': k, 'object_class': c.CLASS_WORKER, 'x': p[0], 'y': p[1], 'z': p[2]}
            for k, p in enumerate(in_sensor)])
        odom = sc.site_to_odom(site, origin)
        odom[:, 0] += shift_m
        tracks, ident, agents = [], [], []
        for k, (o, p) in enumerate(zip(ws, odom, strict=True)):
            tid = k + 1
            if swap_at is not None and r >= swap_at:
                tid = 2 if k == 0 else 1 if k == 1 else tid
            t = {'name': f'track/{tid}', 'id': str(tid), 'class': 'worker', 'x_m': f'{p[0]:.6g}',
                 'y_m': f'{p[1]:.6g}', 'status': 'moving', 'confirmed': 'true',
                 'occluded': 'false'}
            tracks.append(t)
            wid = o['worker_id'] or ''
            if swap_identity and wid in ('w1', 'w2'):
                wid = 'w2' if wid == 'w1' else 'w1'
            ident.append(dict(t, identity='MATCHED' if wid else 'NO_CANDIDATE', worker_id=wid))
            delayed = truth.revolutions[max(0, r - alert_delay_revs)]
            inside = next(q for q in delayed['objects']
                          if q['object_id'] == o['object_id'])['in_motion_area']
            level = 'DANGER' if inside else 'CLEAR'
            if extra_danger and k == 1 and 100 <= r < 110:
                level = 'DANGER'
            agents.append({'name': f'agent/{tid}', 'track_id': str(tid), 'level': level,
                           'x_m': t['x_m'], 'y_m': t['y_m']})
        sp = rev['sensor_pose']
        o_xy = sc.site_to_odom(np.array([[sp['x'], sp['y'], sp['z']]]), origin)[0]
        rec.add(sc.T_ODOM, stamp, recv, [{'x': o_xy[0], 'y': o_xy[1], 'z': 0.0,
                                          'yaw': sp['yaw'] - origin['yaw'] + odom_yaw_error}])
        rec.add(sc.T_TRACKS, stamp, recv, tracks)
        rec.add(sc.T_IDENTIFIED, stamp, recv, ident)
        if alerts:
            overall = 'DANGER' if any(a['level'] == 'DANGER' for a in agents) else 'CLEAR'
            rec.add(sc.T_ALERTS, stamp, recv + 5_000_000, [
                {'name': c.OVERALL_STATUS_NAME, 'level': overall, 'protection': 'ok',
                 'revolution_stamp_ns': str(stamp)}, *agents])
        if r == 60:
            rec.add(sc.T_ACTIVITIES, stamp, recv, [
                {'name': 'activity/alerted_near_construction_vehicle/1',
                 'kind': 'alerted_near_construction_vehicle',
                 'agent_id': '1', 'state': 'started', 'start_ns': str(stamp)}])
    return rec


def test_scorecard_gives_perfect_scores_when_fed_the_ground_truth() -> None:
    truth = make_truth()
    rep = sc.score(truth, perfect_recording(truth))
    assert rep['detection']['precision'] == 1.0
    assert rep['detection']['recall'] == 1.0
    assert rep['mot']['mota'] == pytest.approx(1.0)
    assert rep['mot']['idf1'] == pytest.approx(1.0)
    assert rep['mot']['motp_m'] == pytest.approx(0.0, abs=1e-4)
    assert rep['mot']['id_switches'] == 0
    assert rep['mot']['status_accuracy'] == 1.0
    assert rep['identity']['accuracy'] == 1.0
    assert rep['identity']['time_to_first_correct_s_median'] == 0.0
    assert rep['alerts']['entries'] == 1
    assert rep['alerts']['recall'] == 1.0
    assert rep['alerts']['precision'] == 1.0
    assert rep['alerts']['latency_p50_s'] == 0.0
    assert rep['alerts']['false_danger_per_10min'] == 0.0
    assert rep['alerts']['fault_latency_s'] is None  # no dropout in this scenario
    assert rep['activities']['precision'] == 1.0
    assert rep['activities']['recall'] == 1.0
    assert rep['perf']['revolutions'] == 160
    assert rep['perf']['e2e_latency_p50_ms'] == pytest.approx(25.0)
    assert rep['perf']['cpu_ms_per_revolution']['total'] == pytest.approx(600.0 / 160)


def test_scorecard_is_perfect_with_a_swinging_sensor_because_frames_are_handled() -> None:
    truth = make_truth(swing=True)
    rep = sc.score(truth, perfect_recording(truth))
    assert rep['detection']['recall'] == 1.0
    assert rep['mot']['mota'] == pytest.approx(1.0)
    assert rep['mot']['motp_m'] == pytest.approx(0.0, abs=1e-4)


def test_tracks_shifted_inside_the_gate_cost_motp_but_not_mota() -> None:
    truth = make_truth()
    rep = sc.score(truth, perfect_recording(truth, shift_m=0.3))
    assert rep['mot']['mota'] == pytest.approx(1.0)
    assert rep['mot']['motp_m'] == pytest.approx(0.3, abs=1e-3)
    assert rep['mot']['position_rmse_m'] == pytest.approx(0.3, abs=1e-3)


def test_tracks_shifted_beyond_the_gate_are_each_a_miss_and_a_false_positive() -> None:
    truth = make_truth()
    rep = sc.score(truth, perfect_recording(truth, shift_m=0.8))
    # MOTA = 1 - (misses + false positives) / objects = 1 - 2.
    assert rep['mot']['mota'] == pytest.approx(-1.0)
    assert rep['mot']['misses'] == rep['mot']['gt_observations']
    assert rep['identity']['accuracy'] is None  # no matched track-time at all


def test_swapped_track_ids_count_two_switches_and_halve_idf1() -> None:
    truth = make_truth(n_revs=160)
    rep = sc.score(truth, perfect_recording(truth, swap_at=80))
    assert rep['mot']['id_switches'] == 2
    assert rep['mot']['mota'] == pytest.approx(1.0 - 2 / 320)
    assert rep['mot']['idf1'] == pytest.approx(0.5)


def test_swapped_identities_score_zero_identity_accuracy() -> None:
    truth = make_truth()
    rep = sc.score(truth, perfect_recording(truth, swap_identity=True))
    assert rep['identity']['accuracy'] == 0.0
    assert rep['identity']['workers_never_correct'] == 2
    assert rep['mot']['idf1'] == pytest.approx(1.0)  # the tracks themselves are right


def test_untagged_person_labelled_with_a_name_is_counted() -> None:
    truth = make_truth(n_workers=3, untagged=True)
    rec = perfect_recording(truth)
    for m in rec.topic(sc.T_IDENTIFIED):
        for d in m.items:
            if d['id'] == '3':
                d.update(identity='MATCHED', worker_id='w1')
    rep = sc.score(truth, rec)
    assert rep['identity']['untagged_labelled_s'] == pytest.approx(16.0)
    assert rep['identity']['accuracy'] == 1.0  # tagged workers are still right


def test_identity_accuracy_counts_from_15_s_of_co_observation_of_each_track() -> None:
    # 30 s; at 10 s the tracker re-creates both tracks with new ids and fusion names them
    # only 12 s later: that is within the new tracks' 15 s of co-observation, so accuracy
    # is still 1.0 (the former first-seen definition counted the 12 s as wrong).
    truth = make_truth(n_revs=300)
    rec = perfect_recording(truth)
    for r, (m_t, m_i) in enumerate(zip(rec.topic(sc.T_TRACKS), rec.topic(sc.T_IDENTIFIED),
                                       strict=True)):
        for d in (*m_t.items, *m_i.items):
            if r >= 100:
                d['id'] = str(int(d['id']) + 10)
                d['name'] = f'track/{d["id"]}'
        for d in m_i.items:
            if 100 <= r < 220:
                d.update(identity='AMBIGUOUS', worker_id='')
    rep = sc.score(truth, rec)
    assert rep['identity']['accuracy'] == 1.0
    # from 15 s after first seen: 150 revolutions per worker, 70 of them unnamed
    assert rep['identity']['accuracy_after_first_seen'] == pytest.approx(80 / 150)
    assert rep['identity']['time_to_first_correct_s_median'] == 0.0


def test_late_alerts_report_their_latency() -> None:
    truth = make_truth()
    rep = sc.score(truth, perfect_recording(truth, alert_delay_revs=3))
    assert rep['alerts']['recall'] == 1.0
    assert rep['alerts']['latency_p50_s'] == pytest.approx(0.3)
    assert rep['alerts']['latency_p95_s'] == pytest.approx(0.3)


def test_danger_coverage_counts_the_revolutions_inside_left_unalerted() -> None:
    truth = make_truth()
    inside = sum(o['in_motion_area'] for r in truth.revolutions for o in r['objects']
                 if o['class'] == 'worker')
    assert inside > 10
    rep = sc.score(truth, perfect_recording(truth))
    assert rep['alerts']['danger_coverage'] == 1.0
    assert rep['alerts']['danger_uncovered_max_s'] == 0.0
    # DANGER from the fourth revolution inside: the entry is alerted (recall 1) but the
    # first three revolutions inside were not.
    rep = sc.score(truth, perfect_recording(truth, alert_delay_revs=3))
    assert rep['alerts']['recall'] == 1.0
    assert rep['alerts']['danger_coverage'] == pytest.approx((inside - 3) / inside)
    assert rep['alerts']['danger_uncovered_max_s'] == pytest.approx(0.3)


def test_missing_danger_alerts_score_zero_recall() -> None:
    truth = make_truth()
    rec = perfect_recording(truth)
    for m in rec.topic(sc.T_ALERTS):
        for d in m.items:
            d['level'] = 'CLEAR'
    rep = sc.score(truth, rec)
    assert rep['alerts']['recall'] == 0.0
    assert rep['alerts']['latency_p50_s'] is None
    assert rep['alerts']['danger_coverage'] == 0.0


def test_a_danger_for_a_worker_outside_the_motion_area_is_a_false_danger() -> None:
    truth = make_truth()
    rep = sc.score(truth, perfect_recording(truth, extra_danger=True))
    assert rep['alerts']['danger_events'] == 2
    assert rep['alerts']['precision'] == 0.5
    # One false event in 16 s of site time.
    assert rep['alerts']['false_danger_per_10min'] == pytest.approx(600.0 / 16.0)


def test_fault_latency_is_measured_from_the_dropout_start() -> None:
    truth = make_truth(dropout=(100, 130))
    rep = sc.score(truth, perfect_recording(truth))
    assert rep['alerts']['fault_latency_s'] == pytest.approx(0.15)
    assert rep['alerts']['fault_recovery_s'] == pytest.approx(0.125)
    # Revolutions without sensor data are not scored as misses.
    assert rep['detection']['recall'] == 1.0


def test_a_dropout_never_reported_as_fault_is_never() -> None:
    truth = make_truth(dropout=(100, 130))
    rec = perfect_recording(truth)
    for m in rec.topic(sc.T_ALERTS):
        for d in m.items:
            if d['level'] == 'FAULT':
                d['level'] = 'CLEAR'
    assert sc.score(truth, rec)['alerts']['fault_latency_s'] == 'never'


def test_sections_of_nodes_that_did_not_run_are_null() -> None:
    truth = make_truth(n_revs=20)
    rec = perfect_recording(truth)
    rec.nodes = ['extraction']
    rep = sc.score(truth, rec)
    assert rep['detection']['recall'] == 1.0
    for section, keys in (('mot', ('mota', 'motp_m', 'idf1', 'id_switches')),
                          ('identity', ('accuracy', 'time_to_first_correct_s_median')),
                          ('alerts', ('recall', 'precision', 'latency_p50_s', 'latency_p95_s',
                                      'false_danger_per_10min', 'fault_latency_s')),
                          ('activities', ('precision', 'recall'))):
        assert all(rep[section][k] is None for k in keys), section
    assert rep['perf']['revolutions'] == 20


def test_missed_and_phantom_candidates_cost_recall_and_precision() -> None:
    truth = make_truth(n_revs=10)
    rec = perfect_recording(truth)
    for m in rec.topic(sc.T_CANDIDATES):
        m.items = m.items[:1] + [{'id': 9, 'object_class': c.CLASS_WORKER, 'x': 30.0, 'y': 0.0,
                                  'z': 0.0}]
    rep = sc.score(truth, rec)['detection']
    assert rep['recall'] == 0.5
    assert rep['precision'] == 0.5


def test_occluded_workers_are_neither_missed_nor_false_positives() -> None:
    truth = make_truth(n_revs=20)
    for rev in truth.revolutions:
        rev['objects'][1]['visible'] = False
    rep = sc.score(truth, perfect_recording(truth))
    assert rep['detection']['precision'] == 1.0
    assert rep['detection']['recall'] == 1.0
    assert rep['mot']['mota'] == pytest.approx(1.0)
    assert rep['mot']['gt_observations'] == 20


def test_recording_round_trips_through_its_file(tmp_path) -> None:
    truth = make_truth(n_revs=30)
    rec = perfect_recording(truth)
    rec.save(tmp_path / 'rec.jsonl')
    again = sc.Recording.load(tmp_path / 'rec.jsonl')
    assert sc.score(truth, again) == sc.score(truth, rec)


def test_truth_loads_from_json_lines(tmp_path) -> None:
    import json

    truth = make_truth(n_revs=5, dropout=(2, 3))
    path = tmp_path / 'truth.jsonl'
    path.write_text(''.join(json.dumps(r) + '\n' for r in truth.revolutions + truth.events))
    again = sc.load_truth(path)
    assert len(again.revolutions) == 5
    assert again.events_of('lidar_dropout')[0]['start_ns'] == T0 + 2 * PERIOD
    assert math.isclose(again.period_ns, PERIOD)


def test_odometry_is_scored_against_the_true_sensor_pose_in_odom() -> None:
    truth = make_truth(swing=True)
    rep = sc.score(truth, perfect_recording(truth))['odometry']
    assert rep['yaw_error_deg_max'] == pytest.approx(0.0, abs=1e-9)
    assert rep['position_error_m_max'] == pytest.approx(0.0, abs=1e-9)
    rep = sc.score(truth, perfect_recording(truth, odom_yaw_error=math.radians(2.0)))['odometry']
    assert rep['yaw_error_deg_median'] == pytest.approx(2.0)


def test_activity_truth_kinds_are_the_contracts_and_old_names_still_score() -> None:
    from ros_cw_safety import contract as c

    def rec_of(kinds: list[tuple[str, int]]) -> sc.Recording:
        rec = sc.Recording({}, ['geofence'])
        for k, (kind, start) in enumerate(kinds):
            rec.add(sc.T_ACTIVITIES, start, start, [{'name': f'activity/{kind}/{k}',
                                                     'kind': kind, 'agent_id': k,
                                                     'start_ns': start}])
        return rec

    pred = rec_of([(c.ACTIVITY_WAITING_ELEVATOR, 10 ** 9), (c.ACTIVITY_ELEVATOR_GET_ON_OFF,
                                                            5 * 10 ** 9)])
    for waiting, boarding in ((c.ACTIVITY_WAITING_ELEVATOR, c.ACTIVITY_ELEVATOR_GET_ON_OFF),
                              ('waiting', 'elevator_get_on')):  # a truth file of an older sim
        truth = sc.Truth([], [
            {'event': 'activity', 'kind': waiting, 'start_ns': 10 ** 9},
            {'event': 'activity', 'kind': boarding, 'start_ns': 5 * 10 ** 9},
            {'event': 'activity', 'kind': c.ACTIVITY_DOOR, 'start_ns': 4 * 10 ** 9}])
        out = sc.score_activities(truth, pred, sc.ScoreConfig())
        assert (out['precision'], out['recall'], out['gt_events']) == (1.0, 1.0, 2)
