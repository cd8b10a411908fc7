"""
Pre-rendered simulation, sent at the sensor's real rate (the eval's default mode).

Ray casting a revolution costs the simulator about as long as the revolution lasts, so on a
loaded machine a live ``cw-safety sim --udp`` falls behind real time, and a late sensor is, to
the driver, a sensor whose clock jumped. The eval therefore renders first and sends afterwards:

1. ``cw-safety sim ... --pcap FILE --beacons-out FILE --truth FILE --t0-ns 0`` writes the
   packets (pcap capture time = the packet's send time), the iBeacon advertisements and the
   ground truth, all on a timeline starting at 0;
2. this module (``python -m ros_cw_safety.evaluation.prerendered``) picks the host time the run
   starts at, moves everything onto it (each packet's microseconds-past-the-hour field is
   rewritten, the truth's and the advertisements' ``*_ns`` stamps are shifted, by whole
   microseconds), writes the shifted truth, and sends packets and advertisements at their due
   host times, as the simulator's own real-time sender does. Sending costs a few percent of a
   core, so it keeps time where ray casting could not.
"""

from __future__ import annotations

import argparse
import heapq
import json
import socket
import struct
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from ros_cw_safety.velodyne import vlp16

HOUR_US = 3_600_000_000
_TIME_KEYS = ('stamp_ns', 'start_ns', 'end_ns', 't0_ns')


def read_pcap(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """
    VLP-16 data packets of a classic pcap, and their capture times.

    Returns payloads (P, 1206) uint8 (the last 1206 bytes of each frame) and capture times
    (P,) int64 ns. Frames of another size (position packets) are skipped.
    """
    data = Path(path).read_bytes()
    if len(data) < 24 or struct.unpack_from('<I', data, 0)[0] != 0xA1B2C3D4:
        raise ValueError(f'{path}: not a little-endian microsecond pcap')
    payloads, stamps = [], []
    off = 24
    size = vlp16.DATA_PACKET_SIZE
    while off + 16 <= len(data):
        sec, usec, incl, _ = struct.unpack_from('<IIII', data, off)
        off += 16
        frame = data[off:off + incl]
        off += incl
        if incl >= size + 42:
            payloads.append(frame[-size:])
            stamps.append(sec * 1_000_000_000 + usec * 1000)
    arr = np.frombuffer(b''.join(payloads), np.uint8).reshape(-1, size).copy()
    return arr, np.asarray(stamps, np.int64)


def shift_packets(payloads: np.ndarray, delta_ns: int) -> None:
    """Move every packet's timestamp field (µs past the hour) by ``delta_ns`` (in place)."""
    if delta_ns % 1000:
        raise ValueError('the shift must be whole microseconds')
    off = vlp16.TIMESTAMP_OFFSET
    ts = payloads[:, off:off + 4].copy().view('<u4').reshape(-1).astype(np.int64)
    ts = (ts + delta_ns // 1000) % HOUR_US
    payloads[:, off:off + 4] = ts.astype('<u4').view(np.uint8).reshape(-1, 4)


def shift_record(rec: dict[str, Any], delta_ns: int) -> dict[str, Any]:
    """A truth or advertisement record with its ``*_ns`` stamps moved by ``delta_ns``."""
    out = dict(rec)
    for k in _TIME_KEYS:
        if isinstance(out.get(k), int):
            out[k] = out[k] + delta_ns
    return out


def _read_jsonl(path: str | Path | None) -> list[dict]:
    if not path or not Path(path).is_file():
        return []
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def _endpoint(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(':')
    return host or '127.0.0.1', int(port)


def main(argv: list[str] | None = None) -> int:
    """Shift a pre-rendered run onto now and send it in real time; returns the exit code."""
    p = argparse.ArgumentParser(prog='prerendered', description=__doc__.split('\n\n')[0])
    p.add_argument('--pcap', required=True)
    p.add_argument('--beacons', default=None, help='advertisements JSONL (from --beacons-out)')
    p.add_argument('--truth-in', required=True)
    p.add_argument('--truth-out', required=True)
    p.add_argument('--udp', required=True, help='driver HOST:PORT')
    p.add_argument('--beacons-udp', default=None, help='fake BlueZ HOST:PORT')
    p.add_argument('--lead-s', type=float, default=0.5,
                   help='start this long after the files are loaded')
    args = p.parse_args(argv)
    t_load = time.perf_counter()
    payloads, capture_ns = read_pcap(args.pcap)
    ads = _read_jsonl(args.beacons)
    truth = _read_jsonl(args.truth_in)
    # Sim time 0 (the sim wrote with --t0-ns 0) becomes this host time, in whole µs.
    t0 = (time.time_ns() + int(args.lead_s * 1e9)) // 1000 * 1000
    shift_packets(payloads, t0)
    with open(args.truth_out, 'w') as f:
        for rec in truth:
            f.write(json.dumps(shift_record(rec, t0), separators=(',', ':')) + '\n')
    items = [(int(t) + t0, 0, i) for i, t in enumerate(capture_ns)]
    if args.beacons_udp:
        items += [(int(a['stamp_ns']) + t0, 1, i) for i, a in enumerate(ads)]
    heapq.heapify(items)
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dst, bdst = _endpoint(args.udp), _endpoint(args.beacons_udp) if args.beacons_udp else None
    late = 0
    worst_ns = 0
    sent = sent_ads = 0
    load_s = time.perf_counter() - t_load
    wall0 = time.perf_counter()
    while items:
        due, kind, i = heapq.heappop(items)
        wait = due - time.time_ns()
        if wait > 0:
            time.sleep(wait / 1e9)
        elif wait < -5_000_000:  # 5 ms, as the simulator counts it
            late += kind == 0
        worst_ns = max(worst_ns, -wait)
        if kind == 0:
            udp.sendto(payloads[i].tobytes(), dst)
            sent += 1
        else:
            a = shift_record(ads[i], t0)
            udp.sendto(json.dumps(a, separators=(',', ':')).encode(), bdst)
            sent_ads += 1
    wall = time.perf_counter() - wall0
    revs = sum(1 for r in truth if 'objects' in r)
    print(f'replay: {revs} revolutions, {sent} packets, {sent_ads} advertisements in '
          f'{wall:.1f} s wall (loaded in {load_s:.1f} s); t0_ns={t0}; {late} late packets; '
          f'worst {worst_ns / 1e6:.1f} ms late', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
