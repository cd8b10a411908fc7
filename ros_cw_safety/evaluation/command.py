"""
``cw-safety eval``: run a scenario through the whole graph and score it against ground truth.

Writes into ``--out``: ``report.json`` (the scorecard, nested as the issue lists it),
``report.md`` (the same as tables), ``birdseye.png``, ``alerts_timeline.png``,
``detection_zone.png``, and the run's raw material (``truth.jsonl``, ``recording.jsonl``,
``graph.yaml``, ``graph.log``, ``render.log`` + ``replay.log``, or ``sim.log`` with
``--live``). ``--rescore`` scores an existing folder again without running anything (after a
scorecard change, or to compare configurations).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any, Callable

from ros_cw_safety.errors import CwSafetyError

# A run is flagged when the sensor stream ended (live) or was at worst (pre-rendered) this far
# behind real time, or when this share of the graph's messages carry stamps of no simulated
# revolution (or of the packets were late).
LAG_WARNING_S = 0.5
UNMATCHED_WARNING = 0.02
KEEP_UP = 0.95  # share of the sent revolutions that must come out of the extraction


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``cw-safety eval``."""
    p.add_argument('--scenario', required=True,
                   help='shipped scenario name (fixed_site, backhoe_swing, crowded, '
                        'sensor_dropout, elevator_hall) or a scenario YAML file')
    p.add_argument('--duration', type=float, default=None,
                   help='seconds of simulated time (default: the scenario\'s duration_s)')
    p.add_argument('--out', required=True, help='output folder (created)')
    p.add_argument('--live', action='store_true',
                   help='let the simulator stream while it renders (default: render first, '
                        'then send at the real rate, which keeps time on a loaded machine)')
    p.add_argument('--fast', action='store_true',
                   help='send packets as fast as the simulator computes them (faster than '
                        'real time; the report warns when the graph dropped revolutions)')
    p.add_argument('--graph', default=None,
                   help='bring-up file of the simulated graph (default: config/sim_graph.yaml)')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='override one node parameter for this run (repeatable), e.g. '
                        '--set tracker.association=nearest (VALUE is YAML)')
    p.add_argument('--no-detection-zone', action='store_true',
                   help='skip the ISO 16001-style detection-zone map (it takes a while)')
    p.add_argument('--rescore', action='store_true',
                   help='score the truth.jsonl and recording.jsonl already in --out again')


def _fmt(v: Any) -> str:
    if v is None:
        return '—'
    if isinstance(v, float):
        return f'{v:.3f}' if abs(v) < 1000 else f'{v:.0f}'
    return str(v)


def report_markdown(report: dict) -> str:
    """The scorecard as Markdown tables (one per section)."""
    lines = [f'# Scorecard: {report.get("scenario", "")}', '']
    run = report.get('run', {})
    if run:
        lines += [f'- simulated: {_fmt(run.get("simulated_s"))} s, '
                  f'{report["perf"]["revolutions"]} revolutions, wall {_fmt(run.get("wall_s"))} s',
                  f'- nodes: {", ".join(run.get("nodes", [])) or "none"}']
        if run.get('left_out'):
            lines.append(f'- not built yet (left out): {", ".join(run["left_out"])}')
        for w in run.get('warnings', []):
            lines.append(f'- warning: {w}')
        lines.append('')
    for section in ('detection', 'odometry', 'mot', 'identity', 'alerts', 'activities', 'perf'):
        if section not in report:
            continue
        values = report.get(section, {})
        lines += [f'## {section}', '', '| metric | value |', '|---|---|']
        for k, v in values.items():
            if isinstance(v, dict):
                for kk, vv in v.items():
                    lines.append(f'| {k}.{kk} | {_fmt(vv)} |')
            elif isinstance(v, list):
                lines.append(f'| {k} | {", ".join(map(str, v)) or "—"} |')
            else:
                lines.append(f'| {k} | {_fmt(v)} |')
        lines.append('')
    pics = report.get('pictures', {})
    if pics:
        lines += ['## pictures', ''] + [f'- {k}: `{v}`' for k, v in pics.items()] + ['']
    return '\n'.join(lines)


def summary_lines(report: dict) -> list[str]:
    """The headline numbers, one line per section (what the demo prints)."""
    d, m, i, a, act, p = (report[k] for k in ('detection', 'mot', 'identity', 'alerts',
                                               'activities', 'perf'))
    cpu = p.get('cpu_ms_per_revolution') or {}
    return [
        f'detection   precision {_fmt(d["precision"])}  recall {_fmt(d["recall"])}',
        f'tracking    MOTA {_fmt(m["mota"])}  MOTP {_fmt(m["motp_m"])} m  '
        f'IDF1 {_fmt(m["idf1"])}  ID switches {_fmt(m["id_switches"])}',
        f'identity    accuracy {_fmt(i["accuracy"])}  '
        f'first correct (median) {_fmt(i["time_to_first_correct_s_median"])} s',
        f'alerts      recall {_fmt(a["recall"])}  precision {_fmt(a["precision"])}  '
        f'latency p50/p95 {_fmt(a["latency_p50_s"])}/{_fmt(a["latency_p95_s"])} s  '
        f'false DANGER/10 min {_fmt(a["false_danger_per_10min"])}  '
        f'fault latency {_fmt(a["fault_latency_s"])} s  '
        f'DANGER coverage {_fmt(a.get("danger_coverage"))} '
        f'(longest unalerted {_fmt(a.get("danger_uncovered_max_s"))} s)',
        f'activities  precision {_fmt(act["precision"])}  recall {_fmt(act["recall"])}',
        f'perf        {p["revolutions"]} revolutions  e2e p50/p99 '
        f'{_fmt(p["e2e_latency_p50_ms"])}/{_fmt(p["e2e_latency_p99_ms"])} ms  '
        f'CPU {_fmt(cpu.get("total"))} ms/revolution',
    ]


# The ISO 16001 targets: a standing body everywhere within 15 m, crouching within 10 m.
ZONE_TARGET_M = {'standing': 15.0, 'crouching': 10.0}


def zone_summary(zone: dict) -> dict:
    """Per body: rings with every grid point detected, share detected within the target."""
    import numpy as np

    need = zone.get('required_rate', 0.9)
    out = {}
    for body, r in zone['bodies'].items():
        rings = np.asarray(r['rings_m'], dtype=float)
        rate = np.asarray(r['rate'], dtype=float)
        ok = [float(x) for x, row in zip(rings, rate, strict=True)
              if np.isfinite(row).any() and np.all(row[np.isfinite(row)] >= need)]
        target = ZONE_TARGET_M.get(body)
        inner = rate[rings <= target] if target else rate
        inner = inner[np.isfinite(inner)]
        out[body] = {
            'height_m': r.get('height_m'),
            'target_radius_m': target,
            'share_detected_within_target': (float(np.mean(inner >= need)) if inner.size
                                             else None),
            'rings_fully_detected_m': ok,
            'full_detection_radius_m': r.get('full_detection_radius_m'),
        }
    # Outside the machine's own shadow (the target), and the software misses.
    from ros_cw_safety.evaluation.detection_zone import summary

    for body, extra in summary(zone, ZONE_TARGET_M).items():
        out[body].update({k: v for k, v in extra.items() if k != 'target_radius_m'})
    return out


def _detection_zone_cached(scenario: str, out: Path, log: Callable[[str], None]) -> dict:
    """The detection-zone map, reused from ``out`` when scenario and code are unchanged."""
    import hashlib

    import ros_cw_safety
    from ros_cw_safety.evaluation.detection_zone import detection_zone as zone_map

    h = hashlib.sha256()
    pkg = Path(ros_cw_safety.__file__).parent
    scn = Path(scenario)
    if not scn.is_file():
        scn = pkg / 'scenarios' / f'{scenario}.yaml'
    files = [scn] if scn.is_file() else []
    for sub in ('sim', 'extraction'):
        files += sorted((pkg / sub).glob('*.py'))
    files.append(pkg / 'evaluation' / 'detection_zone.py')
    for f in files:
        h.update(f.read_bytes())
    key = h.hexdigest()
    cache = out / 'detection_zone.json'
    if cache.is_file():
        try:
            old = json.loads(cache.read_text())
            if old.get('key') == key:
                log('eval: detection-zone map unchanged since the last run; reused')
                return old
        except (OSError, ValueError):
            pass
    log('eval: computing the detection-zone map (test bodies on 1 m rings x 15°) ...')
    t0 = time.monotonic()
    zone = zone_map(scenario)
    zone['key'] = key
    zone['compute_s'] = time.monotonic() - t0
    cache.write_text(json.dumps(zone))
    return zone


def parse_overrides(items: list[str]) -> dict[str, dict[str, Any]]:
    """``['tracker.gate.sigma=3', ...]`` -> ``{'tracker': {'gate': {'sigma': 3}}}``."""
    import yaml
    from ros_cw_safety.errors import ConfigError

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, value = item.partition('=')
        parts = key.strip().split('.')
        if not sep or len(parts) < 2 or not all(parts):
            raise ConfigError(f'--set {item!r}: expected NODE.PARAM=VALUE')
        node = out.setdefault(parts[0], {})
        for p in parts[1:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = yaml.safe_load(value)
    return out


def evaluate(scenario: str, out: Path, *, duration_s: float | None = None, fast: bool = False,
             graph: str | None = None, detection_zone: bool = True, rescore: bool = False,
             overrides: dict[str, dict[str, Any]] | None = None, live: bool = False,
             log: Callable[[str], None] = print) -> dict:
    """Run (or re-score) one scenario; write report.json, report.md and the pictures."""
    from ros_cw_safety.evaluation import plots, scorecard
    from ros_cw_safety.evaluation.runner import EvalError, RunOptions, run_graph

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    if rescore:
        for name in ('truth.jsonl', 'recording.jsonl'):
            if not (out / name).is_file():
                raise EvalError(f'--rescore: {out / name} does not exist')
        recording = scorecard.Recording.load(out / 'recording.jsonl')
        wall_s = recording.meta.get('wall_s')
    else:
        result = run_graph(RunOptions(scenario=scenario, out_dir=out, duration_s=duration_s,
                                      fast=fast, graph_file=Path(graph) if graph else None,
                                      overrides=overrides or {}, live=live, log=log))
        recording = result.recording
        wall_s = result.wall_s
        recording.meta['wall_s'] = wall_s
        recording.save(out / 'recording.jsonl')
    truth = scorecard.load_truth(out / 'truth.jsonl')
    if not truth.revolutions:
        raise EvalError(f'{out / "truth.jsonl"}: the simulator recorded no revolution')
    report: dict[str, Any] = {'scenario': scenario}
    report.update(scorecard.score(truth, recording))
    meta = recording.meta
    simulated_s = len(truth.revolutions) * truth.period_ns / 1e9
    report['run'] = {
        'simulated_s': simulated_s,
        'wall_s': wall_s,
        'fast': meta.get('fast', fast),
        'nodes': recording.nodes,
        'left_out': meta.get('left_out', []),
        'warnings': meta.get('warnings', []),
        'messages': meta.get('counts', {}),
        'sim_cpu_s': meta.get('sim_cpu_s'),
        'sim_cpu_ms_per_revolution': (meta['sim_cpu_s'] * 1000.0 / len(truth.revolutions)
                                      if meta.get('sim_cpu_s') else None),
        'cpu_s_other_processes': meta.get('cpu_s_other', {}),
    }
    stats = meta.get('sim_stats') or {}
    replay = meta.get('replay_stats') or {}
    report['run']['mode'] = meta.get('mode', 'live')
    report['run']['simulator'] = stats
    if replay:
        report['run']['sender'] = replay
    if replay:  # pre-rendered: only the sender has to keep time
        behind_s = replay.get('worst_late_ms', 0.0) / 1000.0
        late_sending = (replay.get('late_fraction', 0.0) > UNMATCHED_WARNING
                        or behind_s > LAG_WARNING_S)
    else:
        behind_s = stats.get('wall_s', 0.0) - simulated_s if stats else 0.0
        late_sending = behind_s > LAG_WARNING_S
    unmatched = sum(report['perf'].get('unmatched_stamps', {}).values())
    matched = sum(report['perf'].get('revolutions_out', {}).values())
    if not meta.get('fast', fast) and (late_sending
                                       or unmatched > UNMATCHED_WARNING * max(matched, 1)):
        msg = (f'the sensor stream fell behind real time ({behind_s:.1f} s behind, '
               f'{stats.get("rev_per_s", 0):.1f} revolutions/s of simulator compute; {unmatched} '
               'messages with stamps of no simulated revolution): the driver re-anchors its '
               'clock, so those revolutions are scored as missed and latencies include the '
               'delay; rerun on a less loaded machine')
        report['run']['warnings'] = [*report['run']['warnings'], msg]
        log(f'eval: warning: {msg}')
    active = sum(1 for r in truth.revolutions if r.get('lidar_active', True))
    through = report['perf'].get('revolutions_out', {}).get(scorecard.T_CANDIDATES, 0)
    if 'extraction' in recording.nodes and through < KEEP_UP * active:
        msg = (f'the graph did not keep up: {active - through} of {active} revolutions never '
               'came out of the extraction (dropped on the way); '
               + ('run without --fast' if meta.get('fast', fast) else 'the machine is loaded'))
        report['run']['warnings'] = [*report['run']['warnings'], msg]
        log(f'eval: warning: {msg}')
    title = f'{scenario}: '
    pics = {
        'birdseye': str(plots.plot_birdseye(truth, recording, out / 'birdseye.png',
                                            title + 'ground truth vs tracks (odom)')),
        'alerts_timeline': str(plots.plot_alert_timeline(truth, recording,
                                                         out / 'alerts_timeline.png')),
    }
    if detection_zone:
        try:
            zone = _detection_zone_cached(scenario, out, log)
        except CwSafetyError as err:
            log(f'eval: detection-zone map skipped: {err}')
            report['detection_zone'] = {'note': str(err)}
        else:
            pics['detection_zone'] = str(plots.plot_detection_zone(
                zone, out / 'detection_zone.png', f'{scenario}: detection zone'))
            report['detection_zone'] = zone_summary(zone)
    report['pictures'] = pics
    (out / 'report.json').write_text(json.dumps(report, indent=2) + '\n')
    (out / 'report.md').write_text(report_markdown(report))
    log(f'eval: {scenario} scored in {time.monotonic() - t0:.1f} s -> {out / "report.json"}')
    return report


def run(args: argparse.Namespace) -> int:
    """Run ``cw-safety eval``."""
    report = evaluate(args.scenario, Path(args.out), duration_s=args.duration, fast=args.fast,
                      graph=args.graph, detection_zone=not args.no_detection_zone,
                      rescore=args.rescore, overrides=parse_overrides(args.set),
                      live=args.live)
    print('\n'.join(summary_lines(report)))
    print(f'report: {Path(args.out) / "report.md"}')
    return 0
