"""
The simulator's run loop: revolutions -> packets, beacons and truth, paced on the host clock.

Real-time mode (any UDP output without ``fast``): sim time 0 is ``t0_ns`` = ``time.time_ns()`` at
the start (plus a short lead so the first revolution is ready); each VLP-16 packet is sent when
its last firing has happened (first firing + packet duration), each advertisement at its own
stamp. A producer thread computes revolutions one ahead; the sending thread only sleeps and
sends. File outputs alone run as fast as the CPU allows, with the same stamps.
"""

from __future__ import annotations

import heapq
import queue
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from ros_cw_safety.sim import outputs as O
from ros_cw_safety.sim.simulator import EventTracker, PacketCarry, Simulator
from ros_cw_safety.sim.truth import TruthWriter
from ros_cw_safety.velodyne import vlp16

LEAD_S = 0.2  # head start of the producer before the first packet is due


@dataclass
class StreamOptions:
    """What to produce and where."""

    duration_s: float
    udp: str | None = None
    pcap: str | None = None
    bag: str | None = None
    beacons_udp: str | None = None
    beacons_out: str | None = None
    truth: str | None = None
    fast: bool = False
    t0_ns: int | None = None
    progress: bool = False


@dataclass
class StreamStats:
    """Counts of one run."""

    revolutions: int = 0
    packets: int = 0
    adverts: int = 0
    late_packets: int = 0  # sent more than 5 ms after their due time (real-time mode)
    compute_s: float = 0.0
    wall_s: float = 0.0
    t0_ns: int = 0
    extra: dict = field(default_factory=dict)


def run_stream(sim: Simulator, opt: StreamOptions) -> StreamStats:
    """Run the simulator for ``opt.duration_s`` into the configured sinks."""
    realtime = (opt.udp is not None or opt.beacons_udp is not None) and not opt.fast
    t0 = opt.t0_ns if opt.t0_ns is not None else time.time_ns() + int(LEAD_S * 1e9 * realtime)
    sim.t0_ns = t0
    stats = StreamStats(t0_ns=t0)
    udp = O.UdpSink(opt.udp, vlp16.DATA_PORT) if opt.udp else None
    budp = O.UdpSink(opt.beacons_udp, 47110) if opt.beacons_udp else None
    pcap = O.PcapSink(opt.pcap) if opt.pcap else None
    bag = O.BagSink(opt.bag) if opt.bag else None
    bout = O.JsonLinesSink(opt.beacons_out) if opt.beacons_out else None
    tfh = open(opt.truth, 'w', encoding='utf-8') if opt.truth else None
    truth = TruthWriter(tfh) if tfh else None
    events = EventTracker(sim)
    n_revs = sim.n_revolutions(opt.duration_s)
    pkt_dur_ns = int(round((vlp16.PACKET_DURATION_DUAL_S if sim.dual
                            else vlp16.PACKET_DURATION_SINGLE_S) * 1e9))
    if truth:
        truth.write({'event': 'sim_start', 'stamp_ns': t0, 't0_ns': t0,
                     'scenario': sim.scenario.name, 'seed': sim.seed,
                     'rpm': sim.scenario.sensor.rpm,
                     'return_mode': sim.scenario.sensor.return_mode,
                     'revolution_s': sim.revolution_s, 'duration_s': opt.duration_s,
                     # 'beacon': the worker's first tag (the id fusion reports him under);
                     # 'beacons': every tag he carries
                     'workers': [{'object_id': w.object_id, 'worker_id': w.worker_id,
                                  'beacon': sim.beacon_of.get(w.object_id, ''),
                                  'beacons': [t.beacon for t in
                                              sim.worker_tags.get(w.worker_id, ())]}
                                 for w in sim.scenario.workers]})
    out_q: queue.Queue = queue.Queue(maxsize=3)
    carry = PacketCarry()
    wall0 = time.perf_counter()

    def produce() -> None:
        try:
            for n in range(n_revs):
                c0 = time.perf_counter()
                rev = sim.revolution_index(n)
                pk, t_first = sim.packets_for(rev, carry)
                ta = n * sim.revolution_s
                ads = sim.advertisements(ta, ta + sim.revolution_s)
                evs = events.update(rev.truth)
                stats.compute_s += time.perf_counter() - c0
                out_q.put((rev, pk, t_first, ads, evs))
            out_q.put(None)
        except BaseException as err:  # noqa: BLE001 - handed to the consumer to re-raise
            out_q.put(err)

    thread = threading.Thread(target=produce, name='sim-producer', daemon=True)
    old_switch = sys.getswitchinterval()
    if realtime:
        sys.setswitchinterval(0.0005)  # the sender must wake every 1.3 ms
    thread.start()
    last_stamp = t0
    try:
        while True:
            item = out_q.get()
            if item is None:
                break
            if isinstance(item, BaseException):
                raise item
            rev, pk, t_first, ads, evs = item
            stamps = t0 + np.rint(t_first * 1e9).astype(np.int64)
            sent_ns = stamps + pkt_dur_ns  # the packet leaves after its last firing
            if truth:
                for ev in evs:
                    truth.write(ev)
                truth.write(rev.truth)
            last_stamp = rev.stamp_ns
            if pcap:
                pcap.write(pk, sent_ns)
            if bag and len(pk):
                bag.write(pk, stamps, int(sent_ns[-1]))
            if bout:
                for a in ads:
                    bout.write(a)
            stats.revolutions += 1
            stats.packets += len(pk)
            stats.adverts += len(ads)
            if udp or budp:
                _send(udp, budp, pk, sent_ns, ads, realtime, stats)
            if opt.progress and rev.index % 50 == 0:
                print(f'sim: {rev.index * sim.revolution_s:7.1f} s', file=sys.stderr)
        if truth:
            for ev in events.finish(last_stamp):
                truth.write(ev)
            truth.write({'event': 'sim_end', 'stamp_ns': last_stamp,
                         'revolutions': stats.revolutions})
    finally:
        sys.setswitchinterval(old_switch)
        for s in (udp, budp, pcap, bag, bout):
            if s is not None:
                s.close()
        if tfh:
            tfh.close()
    stats.wall_s = time.perf_counter() - wall0
    return stats


def _send(udp, budp, pk, sent_ns, ads, realtime: bool, stats: StreamStats) -> None:
    """Send packets and adverts in time order, each at its due host time in real-time mode."""
    items = [(int(t), 0, i) for i, t in enumerate(sent_ns)] if udp else []
    items += [(int(a['stamp_ns']), 1, i) for i, a in enumerate(ads)] if budp else []
    heapq.heapify(items)
    import json

    while items:
        due, kind, i = heapq.heappop(items)
        if realtime:
            wait = (due - time.time_ns()) / 1e9
            if wait > 0:
                time.sleep(wait)
            elif wait < -0.005:
                stats.late_packets += kind == 0
        if kind == 0:
            udp.send(pk[i].tobytes())
        else:
            budp.send(json.dumps(ads[i], separators=(',', ':')).encode())


def default_out(path: str | None) -> str | None:
    """Expand ~ in an output path."""
    return str(Path(path).expanduser()) if path else None
