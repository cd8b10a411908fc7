"""The geofence node over DDS in a real process: alerts, reaction, FAULT, zones, identities."""

from __future__ import annotations

import json
import time

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geofence_feed import Feed
from ros_cw_safety import contract as c
from ros_cw_safety.ros.diagnostics import status_level, values_dict
from ros_cw_safety.ros.qos import LATCHED_QOS
from ros_harness import NodeProcess, wait_until
from visualization_msgs.msg import MarkerArray

ZONES = {'version': 1, 'derived': {'motion_area': True, 'pit': False}, 'zones': [{
    'name': 'spoil', 'category': 'outdoor', 'alert_level': 'CAUTION',
    'polygon': [[20.0, 20.0], [24.0, 20.0], [24.0, 24.0], [20.0, 24.0], [20.0, 20.0]]}]}
PARAMS = {'machine.sensor_offset_x_m': 0.0, 'machine.sensor_offset_y_m': 0.0,
          'machine.max_reach_m': 5.0}


def _overall(arr: DiagnosticArray) -> dict:
    st = arr.status[0]
    assert st.name == c.OVERALL_STATUS_NAME
    d = values_dict(st)
    assert st.message == d['level'] and status_level(st) == c.ALERT_DIAG_LEVEL[d['level']]
    return d


def _agents(arr: DiagnosticArray) -> dict[int, dict]:
    return {int(values_dict(s)['track_id']): values_dict(s) for s in arr.status[1:]}


def _start(tmp_path, ros_env, processes, zones=ZONES, **params):
    zfile = tmp_path / 'zones.yaml'
    zfile.write_text(yaml.safe_dump(zones))
    node = NodeProcess.node('geofence', ros_env, tmp_path, parameters={
        'zones_file': str(zfile), 'transgression_log': str(tmp_path / 'tr.jsonl'),
        **PARAMS, **params})
    processes.append(node)
    return node


def test_alerts_go_from_fault_to_clear_to_danger_and_fault_when_points_stop(
        tmp_path, ros_env, probe, processes) -> None:
    alerts = probe.subscribe(c.TOPIC_ALERTS, DiagnosticArray)
    zones = probe.subscribe(c.TOPIC_ZONES, DiagnosticArray, LATCHED_QOS)
    markers = probe.subscribe(c.TOPIC_ZONE_MARKERS, MarkerArray, LATCHED_QOS)
    node = _start(tmp_path, ros_env, processes)
    # Before any input: FAULT, never CLEAR.
    first = probe.wait_for_messages(c.TOPIC_ALERTS, 1, timeout_s=20.0)[0]
    assert _overall(first)['level'] == 'FAULT'
    assert _overall(first)['protection'] == 'degraded'
    feed = Feed(probe)
    feed.workers[1] = (15.0, 0.0)
    probe.wait_for_subscribers(feed.pubs['tracks'])
    feed.start()
    try:
        wait_until(lambda: alerts and _overall(alerts[-1])['level'] == 'CLEAR', 10.0, 'CLEAR')
        last = alerts[-1]
        assert _agents(last)[1]['level'] == 'CLEAR'
        assert set(_overall(last)) == set(c.OVERALL_KEYS)
        assert set(_agents(last)[1]) == set(c.AGENT_KEYS)
        assert [s.name for s in last.status] == [c.OVERALL_STATUS_NAME, 'agent/1']
        assert float(_overall(last)['revolution_stamp_ns']) > 0
        # Zones: latched, with the configured fence and the derived motion area as WKT.
        wait_until(lambda: any(len(z.status) == 2 for z in zones), 10.0,
                   'zones with the motion area')
        names = {values_dict(s)['name']: values_dict(s) for s in zones[-1].status}
        assert set(names) == {'spoil', 'motion_area'}
        assert names['motion_area']['category'] == 'semi_outdoor'
        assert names['motion_area']['wkt'].startswith('POLYGON')
        assert markers and any(m.type == m.LINE_STRIP for m in markers[-1].markers)
        # A step into the motion area: DANGER on the next revolution, at once.
        n0 = len(alerts)
        feed.move(1, 3.0, 1.0)
        t_move = feed.changed_at[1]

        def danger_index():
            for i in range(n0, len(alerts)):
                if _overall(alerts[i])['level'] == 'DANGER':
                    return i + 1
            return None

        i = wait_until(danger_index, 5.0, 'DANGER') - 1
        reaction = probe.receive_times[c.TOPIC_ALERTS][i] - t_move
        assert reaction < 0.5, reaction
        agent = _agents(alerts[i])[1]
        assert agent['zone'] == 'motion_area'
        assert abs(float(agent['distance_to_bucket_m']) - 2.24) < 0.01
        # The feed keeps going; stopping the points makes it FAULT within 0.5 s.
        feed.send['points'] = False
        t_stop = time.monotonic()
        n1 = len(alerts)

        def fault_index():
            for k in range(n1, len(alerts)):
                if _overall(alerts[k])['level'] == 'FAULT':
                    return k + 1
            return None

        k = wait_until(fault_index, 5.0, 'FAULT') - 1
        assert probe.receive_times[c.TOPIC_ALERTS][k] - t_stop < 0.5
        assert _overall(alerts[k])['faults'] == 'points'
        # Never CLEAR meanwhile, and recovery once points are back.
        time.sleep(0.5)
        assert all(_overall(a)['level'] == 'FAULT' for a in alerts[k:])
        feed.send['points'] = True
        wait_until(lambda: _overall(alerts[-1])['level'] == 'DANGER', 5.0, 'recovery')
        # Out again: the episode goes to the transgression log.
        feed.move(1, 15.0, 0.0)
        wait_until(lambda: _overall(alerts[-1])['level'] == 'CLEAR', 5.0, 'CLEAR again')
        rec = json.loads((tmp_path / 'tr.jsonl').read_text().splitlines()[0])
        assert rec['track_id'] == 1 and rec['duration_s'] > 0.5
    finally:
        feed.stop()
    # The fixed rate holds without new input: ~10 Hz.
    n = len(alerts)
    time.sleep(1.0)
    assert 8 <= len(alerts) - n <= 14
    assert _overall(alerts[-1])['level'] == 'FAULT'
    assert node.alive()


def test_a_replay_restart_is_a_new_timeline_not_a_frozen_decision(
        tmp_path, ros_env, probe, processes) -> None:
    alerts = probe.subscribe(c.TOPIC_ALERTS, DiagnosticArray)
    health = probe.subscribe('/diagnostics', DiagnosticArray)
    _start(tmp_path, ros_env, processes)
    feed = Feed(probe)
    feed.workers[1] = (3.0, 1.0)
    probe.wait_for_subscribers(feed.pubs['tracks'])
    feed.start()
    try:
        wait_until(lambda: alerts and _overall(alerts[-1])['level'] == 'DANGER', 10.0, 'DANGER')
        # The bag starts again from its beginning, a minute earlier, the worker outside:
        # the operator must see that, not the last revolution of the old timeline.
        with feed._lock:
            feed.stamp_offset_ns = -60 * 10**9
            feed.workers[1] = (15.0, 0.0)
        wait_until(lambda: _overall(alerts[-1])['level'] == 'CLEAR', 5.0, 'CLEAR on the new '
                   'timeline')
        assert float(_overall(alerts[-1])['revolution_stamp_ns']) < time.time_ns() - 50e9

        def resets():
            for arr in reversed(list(health)):
                for st in arr.status:
                    if st.name == 'geofence':
                        return values_dict(st).get('resets_backwards')
            return None

        wait_until(lambda: resets() == '1', 5.0, 'the restart counted on /diagnostics')
    finally:
        feed.stop()


def test_identities_name_agents_and_a_dead_identity_node_still_alerts(
        tmp_path, ros_env, probe, processes) -> None:
    alerts = probe.subscribe(c.TOPIC_ALERTS, DiagnosticArray)
    _start(tmp_path, ros_env, processes, **{'staleness.identities_s': 0.5})
    feed = Feed(probe)
    feed.workers[4] = (3.5, 0.0)
    feed.names[4] = 'Tanaka'
    feed.send['identified'] = True
    probe.wait_for_subscribers(feed.pubs['identified'])
    feed.start()
    try:
        def named():
            for arr in reversed(list(alerts)[-5:]):
                agent = _agents(arr).get(4, {})
                if agent.get('worker_name') == 'Tanaka' and _overall(arr)['level'] == 'DANGER':
                    return arr
            return None

        arr = wait_until(named, 20.0, 'the agent named, in DANGER')
        assert _agents(arr)[4]['identity'] == 'MATCHED'
        feed.send['identified'] = False  # the identity node dies

        def still_protected():
            # Wait on the combined state: a loaded machine may delay single revolutions.
            for arr in reversed(list(alerts)[-5:]):
                o = _overall(arr)
                # names age out with the identities: the agent stays alerted, unnamed
                if ('identities' in o['faults'] and o['level'] == 'DANGER'
                        and _agents(arr).get(4, {}).get('worker_name') == ''):
                    return arr
            return None

        last = wait_until(still_protected, 10.0, 'DANGER with stale names')
        assert _overall(last)['protection'] == 'ok'
        assert _agents(last)[4]['worker_name'] == ''
    finally:
        feed.stop()


def test_invalid_zones_file_stops_the_node_with_a_clear_message(
        tmp_path, ros_env, processes) -> None:
    bad = {'zones': [{'name': 'z', 'category': 'outdoor', 'alert_level': 'CAUTION',
                      'polygon': [[0, 0], [4, 4], [4, 0], [0, 4], [0, 0]]}]}
    node = _start(tmp_path, ros_env, processes, zones=bad)
    assert node.wait_exit(20.0) == 2
    out = node.output()
    assert "invalid configuration" in out and "zone 'z': invalid polygon" in out


def test_a_parameter_the_node_does_not_declare_stops_it_with_a_clear_message(
        tmp_path, ros_env, processes) -> None:
    # 'hysteresis_m' belongs in the 'alert' section: at top level rclpy would ignore it.
    node = _start(tmp_path, ros_env, processes, hysteresis_m=0.5)
    assert node.wait_exit(20.0) == 2
    out = node.output()
    assert "invalid configuration" in out and "unknown parameter(s)" in out
    assert 'hysteresis_m' in out
