"""Round trip: record a run's inputs and alerts, replay the inputs into a fresh geofence."""

from __future__ import annotations

import sys
import time

import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from ros_cw_safety import contract as c
from ros_cw_safety.bag.reader import open_bag
from ros_cw_safety.points import empty_points
from ros_cw_safety.ros.diagnostics import make_status, values_dict
from ros_cw_safety.ros.pointcloud2 import to_msg
from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS
from ros_cw_safety.ros.stamps import stamp_to_ns
from ros_harness import NodeProcess, wait_until
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

N_REVOLUTIONS = 35
PERIOD_S = 0.1
INPUTS = (c.TOPIC_POINTS, c.TOPIC_ODOM, c.TOPIC_TRACKS)
ZONES = {'version': 1, 'derived': {'motion_area': True, 'pit': False}, 'zones': []}
# A fixed machine at the sensor, reach 5 m; staleness generous so a busy machine's scheduling
# (judged on the steady clock) never turns a revolution into FAULT in one run and not the other.
PARAMS = {'machine.sensor_offset_x_m': 0.0, 'machine.sensor_offset_y_m': 0.0,
          'machine.max_reach_m': 5.0, 'staleness.points_s': 3.0, 'staleness.odom_s': 3.0,
          'staleness.tracks_s': 3.0}


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def _tracks(stamp_ns: int, i: int) -> DiagnosticArray:
    """A moving bucket, worker 1 walking into the motion area, worker 2 standing far off."""
    arr = DiagnosticArray()
    arr.header.stamp = _stamp(stamp_ns)
    arr.header.frame_id = c.FRAME_ODOM
    rows = [(99, 'bucket', 5.0, 0.0, 0.5), (1, 'worker', 9.0 - 0.15 * i, 1.0, -1.5),
            (2, 'worker', 15.0, -3.0, 0.0)]
    for tid, cls, x, y, vx in rows:
        arr.status.append(make_status(f'track/{tid}', 0, cls, {
            'id': tid, 'class': cls, 'x_m': x, 'y_m': y, 'z_m': -1.0, 'vx_mps': vx,
            'vy_mps': 0.0, 'size_x_m': 0.5, 'size_y_m': 0.5, 'size_z_m': 1.7, 'height_m': 1.7,
            'status': 'moving' if vx else 'stopping', 'occluded': False, 'confirmed': True,
            'age_s': 5.0, 'last_seen_ns': stamp_ns, 'pos_std_m': 0.05}))
    return arr


def _decisions(alerts: list[DiagnosticArray]) -> dict[int, tuple[set, set]]:
    """Revolution stamp -> (overall levels, {(track_id, level)}) of the alerts describing it."""
    out: dict[int, tuple[set, set]] = {}
    for a in alerts:
        overall = values_dict(a.status[0])
        assert a.status[0].name == c.OVERALL_STATUS_NAME
        rev = int(overall['revolution_stamp_ns'])
        if rev == 0:
            continue  # before the first revolution
        assert stamp_to_ns(a.header.stamp) == rev  # an alert carries its revolution's stamp
        levels, agents = out.setdefault(rev, (set(), set()))
        levels.add(overall['level'])
        agents.add(frozenset((int(values_dict(s)['track_id']), values_dict(s)['level'])
                             for s in a.status[1:]))
    return out


def test_replayed_run_gives_the_recorded_alerts(ros_env, probe, processes, tmp_path):
    zfile = tmp_path / 'zones.yaml'
    zfile.write_text(yaml.safe_dump(ZONES))
    params = {'zones_file': str(zfile), **PARAMS}
    live = NodeProcess.node('geofence', ros_env, tmp_path, name='geofence_live',
                            parameters=params)
    # The replay's geofence starts now too (on its own topics, idle until /clock comes).
    fresh = NodeProcess.node('geofence', ros_env, tmp_path, name='geofence_replay',
                             parameters={**params, 'use_sim_time': True},
                             remaps={t: f'replay/{t}' for t in (*INPUTS, c.TOPIC_ALERTS)})
    bag = tmp_path / 'run'
    rec = NodeProcess([sys.executable, '-m', 'ros_cw_safety.cli', 'record', '-q', '--topics',
                       *INPUTS, c.TOPIC_ALERTS, '--out', str(bag)],
                      ros_env, tmp_path / 'record.log', 'record')
    processes += [live, fresh, rec]

    # 1) The live run: the upstream graph's outputs at 10 Hz, recorded with the live alerts.
    live_alerts = probe.subscribe(c.TOPIC_ALERTS, DiagnosticArray)
    pubs = {c.TOPIC_POINTS: probe.publisher(c.TOPIC_POINTS, PointCloud2, SENSOR_QOS),
            c.TOPIC_ODOM: probe.publisher(c.TOPIC_ODOM, Odometry, RELIABLE_QOS),
            c.TOPIC_TRACKS: probe.publisher(c.TOPIC_TRACKS, DiagnosticArray, RELIABLE_QOS)}
    for pub in pubs.values():  # the live geofence and the recorder
        probe.wait_for_subscribers(pub, 2, 30.0)
    wait_until(lambda: probe.node.count_subscribers('/alerts') >= 2, 30.0, 'recorder on alerts')
    probe.wait_for_messages(c.TOPIC_ALERTS, 1, 20.0)  # the live geofence publishes
    cloud = empty_points(500)
    cloud['z'] = -2.0
    stamps = []
    for i in range(N_REVOLUTIONS):
        now = time.time_ns()
        stamps.append(now)
        pubs[c.TOPIC_POINTS].publish(to_msg(cloud, Header(stamp=_stamp(now),
                                                          frame_id=c.FRAME_SENSOR)))
        odom = Odometry()
        odom.header.stamp = _stamp(now)
        odom.header.frame_id, odom.child_frame_id = c.FRAME_ODOM, c.FRAME_SENSOR
        odom.pose.pose.orientation.w = 1.0
        pubs[c.TOPIC_ODOM].publish(odom)
        pubs[c.TOPIC_TRACKS].publish(_tracks(now, i))
        time.sleep(PERIOD_S)  # pacing of a real-time stream, not a wait for a result
    wait_until(lambda: str(stamps[-1]) in {values_dict(a.status[0])['revolution_stamp_ns']
                                           for a in list(live_alerts)},
               10.0, 'the live alert of the last revolution')
    live.stop()
    rc = rec.stop()
    assert rc == 0 and 'LOST' not in rec.log_path.read_text(), rec.log_path.read_text()

    with open_bag(bag) as b:
        inputs = {t: [stamp_to_ns(deserialize_message(d, DiagnosticArray).header.stamp)
                      for _, _, d in b.messages([f'/{t}'])] if t == c.TOPIC_TRACKS else
                  b.topics[f'/{t}'].message_count for t in INPUTS}
        recorded = [deserialize_message(d, DiagnosticArray)
                    for _, _, d in b.messages(['/alerts'])]
    want = _decisions(recorded)
    # Every revolution recorded, in order (the recorder's subscription may match a moment
    # after the first revolution, and stops right after the last).
    bagged = inputs[c.TOPIC_TRACKS]
    i0 = stamps.index(bagged[0])
    assert bagged == stamps[i0:i0 + len(bagged)] and len(bagged) >= N_REVOLUTIONS - 2, inputs
    assert inputs[c.TOPIC_ODOM] >= len(bagged) and inputs[c.TOPIC_POINTS] >= len(bagged) - 1
    assert set(want) <= set(stamps)  # the last one's alert may have been in flight
    # The run went CLEAR -> CAUTION -> DANGER for worker 1; worker 2 stayed CLEAR.
    seen = {lvl for _, agents in want.values() for s in agents for tid, lvl in s if tid == 1}
    assert {'CLEAR', 'CAUTION', 'DANGER'} <= seen, want

    # 2) Replay the recorded inputs (not the alerts) on /clock into the fresh geofence.
    replayed = probe.subscribe('/replay/alerts', DiagnosticArray)
    play = NodeProcess([sys.executable, '-m', 'ros_cw_safety.cli', 'replay', str(bag), '-q',
                        '--topics', *INPUTS, '--wait-for-subscribers', '20', '--remap',
                        *(f'{t}:=replay/{t}' for t in INPUTS)],
                       ros_env, tmp_path / 'replay.log', 'replay')
    processes.append(play)
    assert play.wait_exit(40) == 0, play.output()
    # Every change of decision is published at once (the 10 Hz repeats run on /clock, which
    # stops with the bag), so each revolution where the recorded alerts changed comes back.
    revs = sorted(want)
    changes = {r for p, r in zip(revs, revs[1:], strict=False)
               if want[r][1] != want[p][1]} - {stamps[-1]}
    assert changes, want
    wait_until(lambda: changes <= set(_decisions(list(replayed))), 10.0,
               'the replayed alerts of every recorded change')
    got = _decisions(list(replayed))
    assert set(got) <= set(stamps)  # the recording's stamps, not the host clock

    # 3) Same decisions for every revolution both runs published (the first and the last may
    # differ: inputs arriving before the first revolution, FAULT once the inputs stop).
    common = sorted(set(want) & set(got) - {stamps[0], bagged[0], bagged[-1], stamps[-1]})
    assert len(common) >= N_REVOLUTIONS // 2, (sorted(want), sorted(got))
    for rev in common:
        assert got[rev] == want[rev], (stamps.index(rev), want[rev], got[rev])
