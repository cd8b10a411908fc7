"""
The umbrella CLI ``cw-safety`` (subcommands import their heavy modules lazily).

Each subcommand lives in a module exposing ``add_arguments(parser)`` and ``run(args) -> int``;
``main()`` returns the exit code. Errors the user can fix (bad config, missing file) are one
clear line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from ros_cw_safety.errors import CwSafetyError

# subcommand -> (module, one-line help). Modules are imported only when their command runs.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    'bringup': ('ros_cw_safety.bringup.command', 'start the node graph from a bring-up YAML'),
    'demo': ('ros_cw_safety.sim.demo', 'run the simulated backhoe site through the graph'),
    'decode': ('ros_cw_safety.velodyne.command', 'decode a pcap or rosbag2 of VLP-16 data to PCD'),
    'sim': ('ros_cw_safety.sim.command', 'simulate a construction site (VLP-16 + iBeacons)'),
    'eval': ('ros_cw_safety.evaluation.command', 'run a scenario through the graph and score it'),
    'replay': ('ros_cw_safety.bag.replay_command', 'replay a rosbag2 into the graph'),
    'record': ('ros_cw_safety.bag.record_command', 'record the graph to rosbag2 MCAP'),
    'display': ('ros_cw_safety.nodes.display', 'serve the operator display web page'),
}


def build_parser(available: dict[str, tuple[str, str]] | None = None) -> argparse.ArgumentParser:
    """The argument parser with every subcommand whose module is installed."""
    parser = argparse.ArgumentParser(
        prog='cw-safety', description='Excavator worker safety (VLP-16 + BLE iBeacon).'
    )
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name, (module_name, help_text) in (available or SUBCOMMANDS).items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name and module_name.startswith(err.name):
                continue  # capability not built yet
            raise
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cw-safety``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    available = SUBCOMMANDS
    if argv and argv[0] in SUBCOMMANDS:
        available = {argv[0]: SUBCOMMANDS[argv[0]]}  # import only what runs
    parser = build_parser(available)
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except CwSafetyError as err:
        print(f'cw-safety {args.command}: error: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
