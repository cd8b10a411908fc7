"""The tracker node over DDS: candidates + odometry matched by stamp -> stable tracks in odom."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from ros_cw_safety.contract import (
    TOPIC_CANDIDATES,
    TOPIC_ODOM,
    TOPIC_TRACK_MARKERS,
    TOPIC_TRACKS,
    TRACK_KEYS,
)
from ros_cw_safety.nodes.odometry import odometry_msg
from ros_cw_safety.odometry.odometry import OdometryResult
from ros_cw_safety.ros.diagnostics import status_level, values_dict
from ros_cw_safety.ros.pointcloud2 import to_msg
from ros_cw_safety.ros.qos import SENSOR_QOS
from ros_harness import NodeProcess, wait_until
from std_msgs.msg import Header
from tracking_synthetic import candidates, stamp, to_sensor, yaw_pose
from visualization_msgs.msg import MarkerArray


def _odom(k: int, pose) -> Odometry:
    import numpy as np

    r = OdometryResult(
        stamp_ns=stamp(k), pose=pose, pose_end=pose, linear_velocity=np.zeros(3),
        angular_velocity=np.zeros(3), covariance=np.eye(6) * 1e-3, status='ok',
        registration_ms=1.0, n_points_in=1, n_points_used=1, n_points_excluded=0,
        n_points_invalid=0, degenerate=False, weakest_constraint=0.3, threshold_m=0.5,
        correction_m=0.0, correction_deg=0.0, resets=0)
    return odometry_msg(r)


def _cands(k: int, rows) -> object:
    h = Header(frame_id='velodyne')
    h.stamp.sec, h.stamp.nanosec = divmod(stamp(k), 1_000_000_000)
    return to_msg(candidates(rows), h)


def _warm_up(probe, tracks, cand_pub, odom_pub=None) -> int:
    # Discovery of the node's publisher can lag its subscriptions: send empty revolutions
    # (stamped before the test's) until one comes back, then forget them.
    import numpy as np

    for i in range(100):
        k = -100 + i
        if odom_pub is not None:
            odom_pub.publish(_odom(k, np.eye(4)))
        cand_pub.publish(_cands(k, []))
        try:
            wait_until(lambda: tracks, 0.3, 'warm-up tracks')
            break
        except AssertionError:
            continue
    wait_until(lambda: tracks, 5.0, 'warm-up tracks')
    n = len(tracks)
    del tracks[:]
    return n


def test_tracker_node_tracks_a_worker_in_odom_while_the_scanner_swings(
        tmp_path, ros_env, probe, processes) -> None:
    tracks = probe.subscribe(TOPIC_TRACKS, DiagnosticArray)
    markers = probe.subscribe(TOPIC_TRACK_MARKERS, MarkerArray)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    processes.append(NodeProcess.node('tracker', ros_env, tmp_path,
                                      parameters={'odom_wait_s': 2.0}))
    cand_pub = probe.publisher(TOPIC_CANDIDATES, type(_cands(0, [])), SENSOR_QOS)
    odom_pub = probe.publisher(TOPIC_ODOM, Odometry)
    probe.wait_for_subscribers(cand_pub, timeout_s=15.0)
    probe.wait_for_subscribers(odom_pub, timeout_s=15.0)
    _warm_up(probe, tracks, cand_pub, odom_pub)
    n = 30
    for k in range(n):
        pose = yaw_pose(math.radians(3.0) * k)  # 30 deg/s swing
        worker_odom = (5.0 + 0.1 * k, 2.0)  # walking 1 m/s along x in odom
        xy = to_sensor([worker_odom], pose)[0]
        # Candidates first, odometry after: the node must match them by stamp.
        cand_pub.publish(_cands(k, [(xy[0], xy[1])]))
        odom_pub.publish(_odom(k, pose))
        wait_until(lambda k=k: len(tracks) >= k + 1, 10.0, f'tracks of revolution {k}')
    assert [a.header.stamp.sec * 10**9 + a.header.stamp.nanosec for a in tracks[:n]] == \
        [stamp(k) for k in range(n)]
    assert all(a.header.frame_id == 'odom' for a in tracks)
    assert len(tracks[0].status) == 0  # published every revolution, even empty
    last = tracks[n - 1].status
    assert [s.name for s in last] == ['track/1']
    v = values_dict(last[0])
    assert tuple(v) == TRACK_KEYS and last[0].message == 'worker'
    assert abs(float(v['x_m']) - (5.0 + 0.1 * (n - 1))) < 0.15 and abs(float(v['y_m']) - 2.0) < 0.1
    assert abs(float(v['vx_mps']) - 1.0) < 0.3 and v['status'] == 'moving'
    assert {s.name for a in tracks[3:n] for s in a.status} == {'track/1'}
    wait_until(lambda: markers, 5.0, 'markers')
    assert {m.ns for m in markers[-1].markers if m.ns} >= {'body', 'label', 'velocity', 'trail'}

    def exact_lookups_reported():
        # The health is published on a timer: its first message may predate the swing (load),
        # so wait for one that counts the swing's stamp-exact odometry matches.
        for arr in reversed(list(diags)):
            for st in arr.status:
                if st.name == 'tracker' and int(values_dict(st)['odom_exact']) >= 1:
                    return st
        return None

    health = wait_until(exact_lookups_reported, 10.0,
                        'tracker health counting exact odometry matches')
    # The lifecycle counters are on /diagnostics too (a worker seen every revolution: no coast
    # was stopped in view).
    assert {'tracks_born', 'reidentified', 'coasts_stopped'} <= set(values_dict(health))
    assert int(values_dict(health)['coasts_stopped']) == 0


def test_missing_odometry_is_degraded_on_diagnostics_and_tracking_falls_back(
        tmp_path, ros_env, probe, processes) -> None:
    tracks = probe.subscribe(TOPIC_TRACKS, DiagnosticArray)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    processes.append(NodeProcess.node('tracker', ros_env, tmp_path, parameters={
        'odom_wait_s': 0.05, 'odom_fallback': 'identity'}))
    cand_pub = probe.publisher(TOPIC_CANDIDATES, type(_cands(0, [])), SENSOR_QOS)
    probe.wait_for_subscribers(cand_pub, timeout_s=15.0)
    _warm_up(probe, tracks, cand_pub)
    for k in range(8):
        cand_pub.publish(_cands(k, [(3.0, 1.0), (math.nan, 0.0)]))
        wait_until(lambda k=k: len(tracks) >= k + 1, 10.0, f'tracks of revolution {k}')
    assert [s.name for s in tracks[-1].status] == ['track/1']

    def degraded():
        for arr in list(diags):
            for st in arr.status:
                v = values_dict(st)
                if st.name == 'tracker' and status_level(st) >= 1 and \
                        int(v.get('odom_fallback', 0)) >= 1 and int(v.get('nan_dropped', 0)) >= 1:
                    return st
        return None

    st = wait_until(degraded, 5.0, 'a degraded tracker status')
    assert 'odom' in st.message


def test_invalid_parameter_exits_with_one_error_line(tmp_path, ros_env, processes) -> None:
    proc = NodeProcess.node('tracker', ros_env, tmp_path,
                            parameters={'tracker.association': 'magic'})
    processes.append(proc)
    assert proc.wait_exit(20.0) == 2
    assert 'tracker.association' in proc.output()
