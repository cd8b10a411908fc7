"""
``cw-safety demo``: the simulated backhoe site through the whole graph, scored.

Runs the ``backhoe_swing`` scenario (the scanner on the swinging machine, four workers with
beacons) for about a minute of simulated time through the bring-up, over DDS, exactly as
``cw-safety eval`` does, then prints the scorecard and where the pictures are.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

DEMO_SCENARIO = 'backhoe_swing'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``cw-safety demo``."""
    p.add_argument('--duration', type=float, default=60.0,
                   help='seconds of simulated time (default 60)')
    p.add_argument('--out', default='eval_out/demo',
                   help='output folder for the report and pictures (default ./eval_out/demo)')
    p.add_argument('--scenario', default=DEMO_SCENARIO, help=argparse.SUPPRESS)
    p.add_argument('--no-detection-zone', action='store_true',
                   help='skip the detection-zone map')


def run(args: argparse.Namespace) -> int:
    """Run the demo; return 0."""
    from ros_cw_safety.evaluation.command import evaluate, summary_lines

    out = Path(args.out)
    print(f'cw-safety demo: {args.scenario}, {args.duration:g} s of simulated time: rendered '
          f'first, then sent through the whole graph at the sensor\'s real rate (about '
          f'{args.duration + 20:.0f} s), then scored; 3 to 4 minutes in all on a busy 2-core '
          'machine, the detection-zone map included ...', flush=True)
    t0 = time.monotonic()
    report = evaluate(args.scenario, out, duration_s=args.duration,
                      detection_zone=not args.no_detection_zone,
                      log=lambda s: print(s, flush=True))
    print()
    print(f'Scorecard ({args.scenario}, {report["perf"]["revolutions"]} revolutions, '
          f'{time.monotonic() - t0:.0f} s):')
    for line in summary_lines(report):
        print('  ' + line)
    if report['run'].get('left_out'):
        print(f'  (not built yet: {", ".join(report["run"]["left_out"])})')
    print()
    print(f'report:   {out / "report.md"}  ({out / "report.json"})')
    for name, path in report.get('pictures', {}).items():
        print(f'{name + ":":<17} {path}')
    return 0
