"""The identity_fusion node over DDS: identified tracks carry a worker once the series agree."""

from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from ros_cw_safety import contract
from ros_cw_safety.ros.diagnostics import OK, make_status, values_dict
from ros_harness import NodeProcess, wait_until
from visualization_msgs.msg import MarkerArray

UUID = '6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01'


def _stamp(ns: int) -> TimeMsg:
    return TimeMsg(sec=ns // 10**9, nanosec=ns % 10**9)


def test_fusion_node_names_the_tagged_track_and_leaves_the_untagged_one_unnamed(
        tmp_path, ros_env, probe, processes) -> None:
    # match_llr 3 (default 4.5): a lone straight walk is named within the test's time; the
    # test's RSSI has no body blocking, so the node is told so (body_loss_db 0).
    processes.append(NodeProcess.node('identity_fusion', ros_env, tmp_path, parameters={
        'fusion.match_llr': 3.0, 'fusion.body_loss_db': 0.0}))
    ident = probe.subscribe(contract.TOPIC_IDENTIFIED, DiagnosticArray)
    markers = probe.subscribe(contract.TOPIC_IDENTITY_MARKERS, MarkerArray)
    tracks_pub = probe.publisher(contract.TOPIC_TRACKS, DiagnosticArray)
    sight_pub = probe.publisher(contract.TOPIC_SIGHTINGS, DiagnosticArray)
    probe.wait_for_subscribers(tracks_pub, 1, 15.0)
    probe.wait_for_subscribers(sight_pub, 1, 15.0)
    t0 = time.time_ns()
    step = 0

    def publish_step() -> None:
        nonlocal step
        t = step * 0.1
        ns = t0 + int(t * 1e9)
        w1 = (4.0 + 0.5 * t, 1.0)  # Tanaka walks away from the machine
        visitor = (-12.0, 3.0 - 0.2 * t)
        arr = DiagnosticArray()
        arr.header.stamp = _stamp(ns)
        arr.header.frame_id = contract.FRAME_ODOM
        for tid, (x, y) in ((1, w1), (2, visitor)):
            arr.status.append(make_status(f'track/{tid}', OK, 'worker', {
                'id': tid, 'class': 'worker', 'x_m': x, 'y_m': y, 'z_m': 0.0}))
        tracks_pub.publish(arr)
        if step % 3 == 0:
            d = math.sqrt(w1[0] ** 2 + w1[1] ** 2 + 1.0)
            rssi = round(-63 - 20 * math.log10(d) + (1 if step % 2 else -1))
            s = DiagnosticArray()
            s.header.stamp = _stamp(ns)
            s.status.append(make_status(f'beacon/{UUID}/100/1', OK, 'Tanaka', {
                'uuid': UUID, 'major': 100, 'minor': 1, 'address': 'C0:FF:EE:00:00:01',
                'rssi_dbm': rssi, 'smoothed_rssi_dbm': rssi, 'tx_power_dbm': -63.0,
                'distance_m': d, 'worker_id': 'w1', 'known': True, 'stamp_ns': ns}))
            sight_pub.publish(s)
        step += 1

    def named():
        publish_step()
        time.sleep(0.02)
        for arr in list(ident)[-3:]:
            by = {values_dict(s).get('id'): values_dict(s) for s in arr.status}
            if by.get('1', {}).get('identity') == contract.IDENTITY_MATCHED:
                return arr
        return None

    arr = wait_until(named, 30.0, 'track 1 identified as Tanaka')
    by = {values_dict(s).get('id'): values_dict(s) for s in arr.status}
    assert by['1']['worker_name'] == 'Tanaka' and by['1']['beacon'] == f'{UUID}/100/1'
    assert set(contract.IDENTITY_KEYS) <= set(by['1'])
    assert by['2']['identity'] != contract.IDENTITY_MATCHED and by['2']['worker_name'] == ''
    wait_until(lambda: any(m.text.startswith('Tanaka') for a in list(markers)
                           for m in a.markers), 5.0, 'a Tanaka label marker')
