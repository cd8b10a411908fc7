"""
Simulator speed: revolutions per second of wall time on one core (target >= 10).

    .venv/bin/python bench/bench_sim.py [--scenario crowded] [--revolutions 100] [--dual]

Measures ``Simulator.revolution_index`` (ray casting + noise + points + truth) and, separately,
the packet encoding, on a single thread (BLAS/OpenMP threads pinned to 1).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from ros_cw_safety.sim import PacketCarry, Simulator, load_scenario  # noqa: E402


def main() -> int:
    """Run the benchmark and print one line per measurement."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--scenario', default='crowded')
    ap.add_argument('--revolutions', type=int, default=100)
    ap.add_argument('--dual', action='store_true', help='dual-return mode')
    args = ap.parse_args()
    scn = load_scenario(args.scenario)
    if args.dual:
        scn = dataclasses.replace(scn, sensor=dataclasses.replace(scn.sensor,
                                                                  return_mode='dual'))
    sim = Simulator(scn)
    n_workers = len(scn.workers)
    sim.revolution_index(0)  # warm-up
    carry = PacketCarry()
    t_cast = t_pack = 0.0
    n_points = n_packets = 0
    for n in range(1, args.revolutions + 1):
        c0 = time.perf_counter()
        rev = sim.revolution_index(n)
        c1 = time.perf_counter()
        pk, _ = sim.packets_for(rev, carry)
        c2 = time.perf_counter()
        t_cast += c1 - c0
        t_pack += c2 - c1
        n_points += len(rev.points)
        n_packets += len(pk)
    k = args.revolutions
    print(f'scenario {scn.name} ({scn.sensor.mount} sensor, {n_workers} workers, '
          f'{"machine" if scn.machine else "no machine"}, {scn.sensor.return_mode}): '
          f'{k} revolutions')
    print(f'  simulate: {k / t_cast:6.1f} revolutions/s  ({1000 * t_cast / k:.1f} ms each, '
          f'{n_points / k:.0f} points)')
    print(f'  + packets: {k / (t_cast + t_pack):6.1f} revolutions/s  ({1000 * t_pack / k:.2f} ms '
          f'to encode {n_packets / k:.1f} packets)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
