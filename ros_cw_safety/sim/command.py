"""
``cw-safety sim``: simulate a construction site (VLP-16 packets, iBeacons, ground truth).

Examples::

    cw-safety sim --scenario backhoe_swing --udp 127.0.0.1:2368 --beacons-udp 127.0.0.1:47110 \
        --truth truth.jsonl
    cw-safety sim --scenario fixed_site --duration 20 --pcap site.pcap --truth truth.jsonl
    cw-safety sim --scenario crowded --bag crowded_bag --beacons-out beacons.jsonl
"""

from __future__ import annotations

import argparse
import sys

from ros_cw_safety.errors import CwSafetyError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cw-safety sim``."""
    parser.add_argument('--scenario', required=True,
                        help='shipped scenario name (fixed_site, backhoe_swing, crowded, '
                             'sensor_dropout, elevator_hall) or a scenario YAML path')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help="simulated seconds (default: the scenario's duration_s)")
    out = parser.add_mutually_exclusive_group()
    out.add_argument('--udp', metavar='HOST:PORT',
                     help='send VLP-16 packets over UDP at sensor rate (e.g. 127.0.0.1:2368)')
    out.add_argument('--pcap', metavar='FILE', help='write VLP-16 packets to a pcap file')
    out.add_argument('--bag', metavar='DIR',
                     help='write a rosbag2 of velodyne_msgs/VelodyneScan (one per revolution)')
    parser.add_argument('--beacons-udp', metavar='HOST:PORT',
                        help='send iBeacon advertisements as UDP JSON (fake BlueZ input, '
                             'default port 47110)')
    parser.add_argument('--beacons-out', metavar='FILE', help='record advertisements (JSONL)')
    parser.add_argument('--truth', metavar='FILE', help='write ground truth (JSON lines)')
    parser.add_argument('--fast', action='store_true',
                        help='do not pace UDP output in real time (as fast as possible)')
    parser.add_argument('--seed', type=int, default=None, help="override the scenario's seed")
    parser.add_argument('--t0-ns', type=int, default=None,
                        help='host ns of sim time 0 (default: now); for reproducible files')
    parser.add_argument('--registry', default=None,
                        help='worker registry YAML (default: workers.yaml in the config folder)')


def run(args: argparse.Namespace) -> int:
    """Run the simulation; returns the exit code."""
    from ros_cw_safety.sim.scenario import load_scenario
    from ros_cw_safety.sim.simulator import Simulator
    from ros_cw_safety.sim.stream import StreamOptions, run_stream

    scn = load_scenario(args.scenario)
    if args.duration is not None and not args.duration > 0:
        raise CwSafetyError(f'--duration must be > 0, got {args.duration}')
    sim = Simulator(scn, seed=args.seed, registry=args.registry)
    opt = StreamOptions(
        duration_s=args.duration if args.duration is not None else scn.duration_s,
        udp=args.udp, pcap=args.pcap, bag=args.bag, beacons_udp=args.beacons_udp,
        beacons_out=args.beacons_out, truth=args.truth, fast=args.fast, t0_ns=args.t0_ns,
        progress=sys.stderr.isatty())
    stats = run_stream(sim, opt)
    rate = stats.revolutions / stats.compute_s if stats.compute_s > 0 else float('inf')
    print(f'sim {scn.name}: {stats.revolutions} revolutions, {stats.packets} packets, '
          f'{stats.adverts} advertisements in {stats.wall_s:.1f} s wall '
          f'({rate:.1f} revolutions/s of compute); t0_ns={stats.t0_ns}'
          + (f'; {stats.late_packets} late packets' if stats.late_packets else ''))
    return 0
