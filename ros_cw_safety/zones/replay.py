"""
Offline replay of the geofence on what ``cw-safety eval`` recorded (tracks + odom), rescored.

The engine and activity rules run exactly as in the node, on the recorded ``tracks`` and
``odom`` messages in receive order, with the geofence parameters the run used (plus
``--set section.field=value`` overrides), so a change to the alert logic is measured on the
same upstream output without rerunning the graph. Input staleness is not replayed: the
overall level is the agents' (fault latency is only measured live)::

    python -m ros_cw_safety.zones.replay eval_out/backhoe_swing [--set alert.hysteresis_m=0.5]

The recording holds no point cloud, so the zones file's door modifiers take their opened /
closed state from the truth's door events (the live node reads it from the points on the door
leaf). ``--retruth`` re-derives the truth's activity events from its revolution records with
the current simulator rules (sim.simulator.EventTracker), for truth files written by an older
simulator.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from ros_cw_safety import contract as c
from ros_cw_safety.evaluation import scorecard as sc
from ros_cw_safety.rosenv import config_dir
from ros_cw_safety.zones.alerts import GeofenceEngine
from ros_cw_safety.zones.config import GeofenceConfig
from ros_cw_safety.zones.framework import ActivityClassifier, Modifier, Resource, vehicle_zones
from ros_cw_safety.zones.geometry import machine_pose_from_sensor
from ros_cw_safety.zones.site_file import load_site
from ros_cw_safety.zones.track_input import parse_tracks


def _config(params: dict[str, Any]) -> GeofenceConfig:
    def build(cls: type, values: dict[str, Any]) -> Any:
        kw = {}
        for f in dataclasses.fields(cls):
            if f.name not in values:
                continue
            v = values[f.name]
            if dataclasses.is_dataclass(f.type if isinstance(f.type, type) else None):
                v = build(f.type, v)
            elif isinstance(v, dict):
                sub = {x.name: x for x in dataclasses.fields(cls)}[f.name]
                v = build(type(getattr(cls(), sub.name)), v)
            elif isinstance(v, list):
                v = tuple(v)
            kw[f.name] = v
        return cls(**kw)

    return build(GeofenceConfig, params)


def door_timeline(truth: sc.Truth) -> list[tuple[int, str, str]]:
    """(stamp_ns, door name, opened | closed) from the truth's door events, by time."""
    return sorted((int(e['start_ns']), str(e['agent_id']), str(e['state']))
                  for e in truth.events_of('activity') if e.get('kind') == c.ACTIVITY_DOOR)


def retruth(truth: sc.Truth) -> sc.Truth:
    """``truth`` with its activity events re-derived by the current simulator's rules."""
    from ros_cw_safety.sim.scenario import load_scenario
    from ros_cw_safety.sim.simulator import EventTracker, Simulator

    start = next(e for e in truth.events if e.get('event') == 'sim_start')
    sim = Simulator(load_scenario(start['scenario']), int(start['seed']), int(start['t0_ns']))
    tracker = EventTracker(sim)
    acts: list[dict] = []
    for rev in truth.revolutions:
        acts += [e for e in tracker.update(rev) if e.get('event') == 'activity']
    if truth.revolutions:
        acts += tracker.finish(int(truth.revolutions[-1]['stamp_ns']))
    others = [e for e in truth.events if e.get('event') != 'activity']
    return sc.Truth(truth.revolutions, others + acts)


def replay(rec: sc.Recording, cfg: GeofenceConfig,
           doors: list[tuple[int, str, str]] | None = None) -> sc.Recording:
    """
    A copy of ``rec`` whose alerts and activities come from the engine run on its tracks.

    ``doors``: the door modifiers' state changes (:func:`door_timeline`); without them every
    door's state is unknown (no getting on / off, no waiting by a closed door).
    """
    path = Path(cfg.zones_file)
    site = load_site(path if path.is_absolute() else config_dir() / path)
    engine = GeofenceEngine(cfg, site)
    acts = ActivityClassifier(vehicle_zones=vehicle_zones(site))
    resources = [Resource.from_spec(r) for r in site.resources]
    msgs = sorted([(m.recv_ns, 0, m) for m in rec.topic(sc.T_ODOM)]
                  + [(m.recv_ns, 1, m) for m in rec.topic(sc.T_TRACKS)], key=lambda x: x[:2])
    out = sc.Recording(dict(rec.messages), list(rec.nodes), dict(rec.cpu_s), dict(rec.meta))
    out.messages[sc.T_ALERTS], out.messages[sc.T_ACTIVITIES] = [], []
    odom, odom_stamp = None, None
    last = 0
    door_state = {d.name: 'unknown' for d in site.doors}
    door_events = list(doors or [])
    for recv, kind, m in msgs:
        if kind == 0:
            if m.items:
                odom, odom_stamp = m.items[0], m.stamp_ns
            continue
        if m.stamp_ns <= last:
            continue
        last = m.stamp_ns
        parsed = parse_tracks(((str(d.get('name', '')), str(d.get('message', '')),
                                {k: str(v) for k, v in d.items()}) for d in m.items),
                              cfg.alert.agent_classes)
        pose = None
        if odom is not None:
            pose = machine_pose_from_sensor(float(odom['x']), float(odom['y']),
                                            float(odom['yaw']), cfg.machine)
        step = engine.step(m.stamp_ns, pose, parsed.agents, parsed.bucket, odom_stamp)
        items = [{'name': c.OVERALL_STATUS_NAME, 'level': step.level}]
        items += [{'name': f'agent/{a.agent.track_id}', 'track_id': a.agent.track_id,
                   'level': a.level, 'zone': a.zone, 'x_m': a.agent.x_m, 'y_m': a.agent.y_m}
                  for a in step.alerts]
        out.add(sc.T_ALERTS, m.stamp_ns, recv, items)
        while door_events and door_events[0][0] <= m.stamp_ns:
            _, name, state = door_events.pop(0)
            if name in door_state:
                door_state[name] = state
        mods = [Modifier('machine', 'machine', step.machine_state)]
        mods += [Modifier(d.name, d.kind, door_state[d.name], d.area) for d in site.doors]
        levels = {a.agent.track_id: (a.level, a.zone, a.zone_category) for a in step.alerts}
        found = acts.update(step.stamp_ns, [a.agent for a in step.alerts if not a.lost], levels,
                            mods, resources)
        if found:
            out.add(sc.T_ACTIVITIES, m.stamp_ns, recv, [
                {'name': a.key, 'kind': a.kind, 'agent_id': a.agent_id, 'subject': a.subject,
                 'state': a.state, 'start_ns': a.start_ns} for a in found])
    return out


def main(argv: list[str] | None = None) -> int:
    """Replay and print the rescored alerts section (JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('out', help='an eval output folder (recording.jsonl, truth.jsonl)')
    ap.add_argument('--set', action='append', default=[], metavar='SECTION.FIELD=VALUE')
    ap.add_argument('--retruth', action='store_true',
                    help="re-derive the truth's activity events with the current simulator")
    args = ap.parse_args(argv)
    d = Path(args.out)
    rec = sc.Recording.load(d / 'recording.jsonl')
    truth = sc.load_truth(d / 'truth.jsonl')
    if args.retruth:
        truth = retruth(truth)
    params = json.loads(json.dumps(rec.meta.get('parameters', {}).get('geofence', {})))
    for s in args.set:
        key, _, val = s.partition('=')
        *sections, name = key.split('.')
        node = params
        for sec in sections:
            node = node.setdefault(sec, {})
        node[name] = json.loads(val) if val[:1] in '-0123456789tf[' else val
    report = sc.score(truth, replay(rec, _config(params), door_timeline(truth)))
    keys = ('recall', 'precision', 'latency_p95_s', 'false_danger_per_10min', 'entries',
            'danger_events', 'false_danger_events', 'danger_coverage', 'danger_uncovered_max_s')
    alerts = {k: report['alerts'].get(k) for k in keys}
    print(json.dumps({'scenario': d.name, 'alerts': alerts,
                      'activities': report.get('activities')}, default=str))
    return 0


if __name__ == '__main__':
    sys.exit(main())
