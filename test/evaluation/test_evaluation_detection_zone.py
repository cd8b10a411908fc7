"""The detection-zone map: test bodies rendered by the simulator, found by the extraction core."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from ros_cw_safety.evaluation import detection_zone as dz
from ros_cw_safety.evaluation.plots import plot_detection_zone
from ros_cw_safety.sim.scenario import MachinePhase


def test_groups_never_put_shadowing_or_touching_bodies_together() -> None:
    sensor = (0.0, 0.0)
    pts = {k: (8.0 + 2.0 * math.cos(math.radians(15 * k)),
               3.0 + 2.0 * math.sin(math.radians(15 * k))) for k in range(24)}
    groups = dz._groups(pts, sensor)
    assert sorted(k for g in groups for k in g) == list(range(24))
    for g in groups:
        for a in g.values():
            for b in g.values():
                if a is b:
                    continue
                assert math.hypot(a[0] - b[0], a[1] - b[1]) >= 1.5
                da = math.atan2(a[1], a[0]) - math.atan2(b[1], b[0])
                assert abs(math.remainder(da, 2 * math.pi)) > math.radians(3.0)


def test_a_standing_body_in_the_open_is_found_and_the_map_is_drawn(tmp_path) -> None:
    result = dz.detection_zone('fixed_site', rings_m=(4.0,), step_deg=90.0, revolutions=3,
                               bodies={'standing': ('standing', 1.75)})
    body = result['bodies']['standing']
    rate = np.array(body['rate'], dtype=float)
    assert rate.shape == (1, 4)
    # Bearing 0 = the machine's forward direction; the grid point 4 m ahead is open ground.
    assert np.nanmax(rate) == 1.0
    assert body['bearings_rad'] == [0.0, math.pi / 2, math.pi, 3 * math.pi / 2]
    path = plot_detection_zone(result, tmp_path / 'zone.png')
    assert path.stat().st_size > 10_000


def test_grid_points_inside_the_machine_are_not_testable() -> None:
    objs = [{'class': 'machine', 'x_m': 0.0, 'y_m': 0.0, 'yaw_rad': 0.0, 'size_x_m': 4.0,
             'size_y_m': 2.6}]
    assert dz._blocked(objs, 1.0, 0.5)
    assert not dz._blocked(objs, 4.0, 0.0)
    # Nor those on the boom/arm line out to the bucket, or in the bucket (dig pose).
    machine = {'x': 0.0, 'y': 0.0, 'bucket': {'x': 4.7, 'y': -0.25}}
    objs.append({'class': 'bucket', 'x_m': 4.7, 'y_m': -0.25, 'size_x_m': 0.8,
                 'size_y_m': 0.8})
    assert dz._blocked(objs, 3.0, -0.1, machine=machine)
    assert dz._blocked(objs, 5.3, -0.25)
    assert not dz._blocked(objs, 3.0, 1.1, machine=machine)  # beside the arm: testable
    assert not dz._blocked(objs, 6.0, -0.3, machine=machine)  # beyond the bucket


def test_backhoe_map_tells_a_detected_body_in_the_open_from_one_out_of_sight() -> None:
    # 5 m from the swing centre: at 285° (front right, open ground) the standing body is found;
    # at 210° the cab roof (sensor on its front-left corner, 2.75 m up) hides it entirely, which
    # the map reports as out of sight (no points on the body), not as a classification miss.
    result = dz.detection_zone('backhoe_swing', rings_m=(5.0,), step_deg=75.0, revolutions=3,
                               warmup=1, bodies={'standing': ('standing', 1.75)})
    body = result['bodies']['standing']
    bearings = [round(math.degrees(b)) for b in body['bearings_rad']]
    assert bearings == [0, 75, 150, 225, 300]
    rate = dict(zip(bearings, body['rate'][0], strict=True))
    pts = dict(zip(bearings, body['points'][0], strict=True))
    assert rate[300] == 1.0 and pts[300] >= 20
    assert rate[225] == 0.0 and pts[225] < dz.UNSEEN_POINTS
    assert body['status'][0][bearings.index(300)] == dz.DETECTED
    # Nothing but the machine hides it: the machine's own shadow, left out of the target.
    assert body['status'][0][bearings.index(225)] == dz.BLIND


def test_a_body_behind_the_truck_is_occluded_not_blind_and_not_a_miss() -> None:
    # 9 m to the machine's left (bearing 90°) lies behind the parked truck (y 4.45-6.75 m): no
    # points in the scene, in plain sight once the site's static objects are taken away.
    result = dz.detection_zone('backhoe_swing', rings_m=(9.0,), step_deg=90.0, revolutions=3,
                               warmup=1, bodies={'standing': ('standing', 1.75)})
    body = result['bodies']['standing']
    assert body['points'][0][1] < dz.UNSEEN_POINTS
    assert body['status'][0][1] == dz.OCCLUDED
    assert body['status'][0][0] == dz.DETECTED  # straight ahead, open ground


def test_summary_leaves_the_machine_shadow_out_and_lists_the_software_misses() -> None:
    D, B, OC, M, P = dz.DETECTED, dz.BLIND, dz.OCCLUDED, dz.MISSED, dz.PARTIAL
    body = {
        'rings_m': [5.0, 14.0, 16.0],
        'bearings_rad': [0.0, math.pi / 2, math.pi, 3 * math.pi / 2],
        'status': [[D, B, B, D], [D, OC, M, P], [M, M, M, M]],
        'rate': [[1.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.5], [0.0] * 4],
        'points': [[30.0, 0.0, 1.0, 30.0], [12.0, 0.0, 9.5, 11.0], [6.0] * 4],
        'found_as': [[None, 'none', 'none', None], [None, 'none', 'other', 'other'],
                     ['none'] * 4],
        'full_detection_radius_outside_shadow_m': 5.0,
    }
    s = dz.summary({'bodies': {'standing': body}})['standing']
    assert s['target_radius_m'] == 15.0  # the 16 m ring is outside the target
    assert s['grid_points'] == {D: 3, P: 1, M: 1, B: 2, OC: 1}
    assert s['share_detected_outside_shadow'] == 3 / 6  # blind left out, occluded counted
    assert s['share_detected_in_sight'] == 3 / 5
    assert [(m['ring_m'], m['bearing_deg'], m['found_as']) for m in s['misses']] == [
        (14.0, 180.0, 'other'), (14.0, 270.0, 'other')]


def test_the_warm_up_outlasts_the_static_map_and_ends_at_the_starting_machine_pose() -> None:
    from ros_cw_safety.sim import Simulator, load_scenario

    scn = load_scenario('fixed_site')  # a 16 s dig cycle and nothing else
    n = dz.warmup_revolutions(scn, 0.1, static_after_s=5.0)
    assert n == 160  # one whole cycle: longer than 5 s, and the machine is back where it was
    assert dz.warmup_revolutions(scn, 0.1, static_after_s=20.0) == 320
    sim = Simulator(scn)
    m0, m1 = (sim.revolution_index(k).truth['machine'] for k in (0, n))
    assert m0['swing_yaw'] == m1['swing_yaw']
    assert m0['bucket'] == m1['bucket']
    # A machine whose schedule moves it elsewhere (or no machine) keeps the short warm-up.
    travel = dataclasses.replace(scn, machine=dataclasses.replace(
        scn.machine, schedule=(MachinePhase(10.0, 'travel', (2.0, 0.0)),)))
    assert dz.warmup_revolutions(travel, 0.1, static_after_s=5.0) == 3
    assert dz.warmup_revolutions(dataclasses.replace(scn, machine=None), 0.1, 5.0) == 3


def test_a_body_below_the_pit_rim_is_the_sites_shadow_not_the_machines() -> None:
    # fixed_site, 4 m from the swing centre at 345°: the pit (1.4 m deep). A crouching body
    # there is wholly below the ground line (no points), in plain sight on level ground: the
    # terrain hides it, not the machine.
    result = dz.detection_zone('fixed_site', rings_m=(4.0,), step_deg=345.0, revolutions=3,
                               warmup=3, bodies={'crouching': ('crouching', 1.75)})
    body = result['bodies']['crouching']
    assert [round(math.degrees(b)) for b in body['bearings_rad']] == [0, 345]
    assert body['status'][0][0] is None  # straight ahead: the arm and bucket, not testable
    assert body['points'][0][1] < dz.UNSEEN_POINTS
    assert body['open_points'][0][1] >= 4 * dz.UNSEEN_POINTS
    assert body['status'][0][1] == dz.OCCLUDED


def test_a_body_mostly_hidden_by_the_arm_is_out_of_sight_and_one_in_view_is_in_sight() -> None:
    # fixed_site, 5 m from the swing centre: at 45° the arm and bucket (dig pose) stand between
    # the scanner and the body; some lasers pass under them and land on its legs (more than
    # UNSEEN_POINTS), less than half of what lands on it in the open. At 270° (towards the
    # scanner) nothing is in the way.
    result = dz.detection_zone('fixed_site', rings_m=(5.0,), step_deg=45.0, revolutions=3,
                               warmup=3, bodies={'standing': ('standing', 1.75)})
    body = result['bodies']['standing']
    bearings = [round(math.degrees(b)) for b in body['bearings_rad']]
    at = {b: k for k, b in enumerate(bearings)}
    k = at[45]
    assert body['points'][0][k] >= dz.UNSEEN_POINTS
    assert body['visible_share'][0][k] < dz.SIGHT_SHARE
    assert body['status'][0][k] == dz.BLIND
    k = at[270]
    assert body['status'][0][k] == dz.DETECTED
    assert body['visible_share'][0][k] is None  # only computed where not detected


def test_a_head_above_the_lowest_laser_is_the_mounts_blind_zone() -> None:
    # Level VLP-16 3 m up: the lowest laser (-15 deg) meets the ground 11.2 m out; a standing
    # body 5.5 m away shows only its top 0.2 m, a crouching one 8.6 m away its top 0.3 m.
    assert dz.fov_share(3.0, 0.0, 5.5, 1.75) < 0.2
    assert dz.fov_share(3.0, 0.0, 8.6, 1.0) < dz.SIGHT_SHARE
    assert dz.fov_share(3.0, 0.0, 12.0, 1.75) == 1.0
    assert dz.fov_share(1.3, 0.0, 4.0, 1.0) > dz.SIGHT_SHARE  # fixed_site's 1.3 m pole
    # crowded, 5 m behind the swing centre: more than UNSEEN_POINTS land on the head, as many
    # as in the open, and the map calls it the mount's blind zone, not a software miss.
    result = dz.detection_zone('crowded', rings_m=(5.0,), step_deg=90.0, revolutions=3,
                               warmup=3, bodies={'standing': ('standing', 1.75)})
    body = result['bodies']['standing']
    k = [round(math.degrees(b)) for b in body['bearings_rad']].index(270)
    assert body['points'][0][k] >= dz.UNSEEN_POINTS
    assert body['status'][0][k] in (dz.DETECTED, dz.BLIND)  # never a software miss


def test_the_map_colours_by_status_and_reads_results_without_one(tmp_path) -> None:
    from ros_cw_safety.evaluation.plots import _status_from_rate
    # An older result (rate and points only): detected / sometimes / never seen / out of sight.
    old = {'rate': [[1.0, 0.5, 0.0, 0.0]], 'points': [[40.0, 12.0, 9.0, 2.0]]}
    st = _status_from_rate(old, np.array(old['rate']), 0.9)
    assert st.tolist() == [[dz.DETECTED, dz.PARTIAL, dz.MISSED, dz.BLIND]]
    result = {'required_rate': 0.9, 'revolutions': 3, 'bodies': {'standing': {
        'rings_m': [4.0], 'bearings_rad': [0.0, 1.0, 2.0, 3.0], 'height_m': 1.75,
        'rate': [[1.0, 0.0, 0.0, 0.0]], 'points': [[40.0, 30.0, 0.0, 1.0]],
        'status': [[dz.DETECTED, dz.MISSED, dz.OCCLUDED, dz.BLIND]]}}}
    assert plot_detection_zone(result, tmp_path / 'z.png').stat().st_size > 10_000
