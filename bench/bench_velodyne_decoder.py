"""
VLP-16 decoder speed against velodyne-decoder, and the driver node's CPU at 1508 packets/s.

    .venv/bin/python bench/bench_velodyne_decoder.py [--node-seconds 10] [--node-repeat 3]
        [--repeat 20] [--node-only] [--repo CHECKOUT]

1. us per packet on the dual-return bag (603 packets, ../shared/data/vlp16_dual_nebula):
   ours (Vlp16Decoder.decode on batches of 30 packets = one 20 ms read of the node, and of
   151 = one revolution; the RevolutionAssembler (decode + clock + cut) pushed every read, and
   once a revolution as the node does, CutWatch deciding) and velodyne-decoder 3.x on the
   same packets in the same run: its
   ScanDecoder on a prebuilt PacketVector (C++ only) and what a Python driver pays to use it
   (building the PacketVector from the bytes, or StreamDecoder.decode per packet).
2. CPU of the whole vlp16_driver process (user + system, from /proc, and per thread) while
   this process replays the bag's packets over UDP at the dual-return rate, 1508 packets/s,
   stamped like a sensor does (steady firing times on the host's microseconds past the hour).
"""

from __future__ import annotations

import argparse
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
BAG = REPO.parent / 'shared' / 'data' / 'vlp16_dual_nebula'


def _per_packet_us(fns: list, n_packets: int, repeat: int) -> list[float]:
    """
    Best CPU time of each function, us per packet.

    The functions take turns, ``repeat`` rounds, so a load spike on the shared machine hits
    them alike; process CPU time (not wall time) leaves out the time others ran instead.
    """
    best = [float('inf')] * len(fns)
    for fn in fns:
        fn()  # warm-up
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t = time.process_time()
            fn()
            best[i] = min(best[i], time.process_time() - t)
    return [b / n_packets * 1e6 for b in best]


def bench_decoders(repeat: int) -> None:
    import velodyne_decoder as vd
    from ros_cw_safety.velodyne.bag_input import iter_scans
    from ros_cw_safety.velodyne.decoder import Vlp16Decoder
    from ros_cw_safety.velodyne.revolution import CutWatch, RevolutionAssembler

    scans = list(iter_scans(BAG))
    payloads = np.concatenate([s[0] for s in scans])
    stamps = np.concatenate([s[1] for s in scans])
    n = payloads.shape[0]
    dec = Vlp16Decoder()

    def ours(batch: int):
        def run():
            for i in range(0, n, batch):
                dec.decode(payloads[i:i + batch], stamps[i:i + batch])
        return run

    def ours_assembler(read: int, per_revolution: bool):
        def run():
            asm = RevolutionAssembler()
            watch = CutWatch()
            start = 0
            for i in range(0, n, read):
                end = min(i + read, n)
                if not per_revolution or watch.passes_cut(payloads[i:end]) or end == n:
                    asm.push(payloads[start:end], stamps[start:end])
                    start = end
            asm.flush()
        return run

    byts = [r.tobytes() for r in payloads]
    secs = (stamps * 1e-9).tolist()
    vectors = []
    for sc in scans:
        pv = vd.PacketVector()
        for row, s in zip(sc[0], sc[1], strict=True):
            pv.append(vd.VelodynePacket(s * 1e-9, row.tobytes()))
        vectors.append(pv)
    peer = vd.ScanDecoder(vd.Config(model=vd.Model.VLP16))

    def peer_scan():
        for pv in vectors:
            peer.decode(pv, True)

    def peer_scan_from_bytes():
        start = 0
        for sc in scans:
            pv = vd.PacketVector()
            for b, s in zip(byts[start:start + len(sc[0])], secs[start:start + len(sc[0])],
                            strict=True):
                pv.append(vd.VelodynePacket(s, b))
            start += len(sc[0])
            peer.decode(pv, True)

    def peer_stream():
        sd = vd.StreamDecoder(vd.Config(model=vd.Model.VLP16))
        for b, s in zip(byts, secs, strict=True):
            sd.decode(s, b, True)
        sd.finish(True)

    rows = [
        ('ours: Vlp16Decoder.decode, batches of 30 (one 20 ms read)', ours(30)),
        ('ours: Vlp16Decoder.decode, batches of 151 (one revolution)', ours(151)),
        ('ours: RevolutionAssembler.push every 20 ms read (30 packets)',
         ours_assembler(30, False)),
        ('ours: RevolutionAssembler.push once a revolution (the node)',
         ours_assembler(30, True)),
        ('velodyne-decoder ScanDecoder, prebuilt PacketVector', peer_scan),
        ('velodyne-decoder ScanDecoder incl. PacketVector from bytes', peer_scan_from_bytes),
        ('velodyne-decoder StreamDecoder.decode per packet', peer_stream),
    ]
    us = _per_packet_us([fn for _, fn in rows], n, repeat)
    print(f'decoder speed, dual-return bag, {n} packets, best CPU time of {repeat} '
          f'interleaved rounds (velodyne-decoder {vd.__version__}):')
    for (name, _), t in zip(rows, us, strict=True):
        print(f'  {name:<62s} {t:7.2f} us/packet')


def _cpu_s(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as fh:
        parts = fh.read().rsplit(')', 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf('SC_CLK_TCK')


def _thread_cpu_s(pid: int) -> dict[str, float]:
    """CPU seconds of each thread of ``pid`` ('main', others by name#tid)."""
    out: dict[str, float] = {}
    for task in sorted(Path(f'/proc/{pid}/task').iterdir()):
        try:
            name = (task / 'comm').read_text().strip()
            parts = (task / 'stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        key = 'main' if task.name == str(pid) else f'{name}#{task.name}'
        out[key] = (int(parts[11]) + int(parts[12])) / os.sysconf('SC_CLK_TCK')
    return out


def bench_node(seconds: float, repeat: int, repo: Path = REPO) -> None:
    from ros_cw_safety.rosenv import ros_environment
    from ros_cw_safety.velodyne.bag_input import iter_scans

    payloads = np.concatenate([s[0] for s in iter_scans(BAG)])
    rows = [bytearray(r.tobytes()) for r in payloads]
    results = []
    for run in range(repeat):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(('127.0.0.1', 0))
            port = s.getsockname()[1]
        env = dict(os.environ)
        env.update(ros_environment(199, 'localhost'))
        env['PYTHONPATH'] = str(repo)
        log = tempfile.NamedTemporaryFile('w', suffix='.log', delete=False)  # noqa: SIM115
        node = subprocess.Popen(
            [sys.executable, '-m', 'ros_cw_safety.nodes.vlp16_driver', '--ros-args',
             '-p', 'bind_address:=127.0.0.1', '-p', f'port:={port}', '-p', 'position_port:=0'],
            env=env, stdout=log, stderr=subprocess.STDOUT, cwd=repo)
        time.sleep(3.0)  # start-up (imports, DDS) is not the steady state
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        period_ns = int(1e9 / 1508)
        load = os.getloadavg()[0]
        try:
            t_start = time.monotonic_ns()
            # the sensor's clock: steady firing times (what a VLP-16 stamps), not send times
            sensor0_us = time.time_ns() // 1000
            cpu0 = _cpu_s(node.pid)
            thr0 = _thread_cpu_s(node.pid)
            sent = 0
            while True:
                due = t_start + sent * period_ns
                now = time.monotonic_ns()
                if now - t_start > seconds * 1e9:
                    break
                if due > now:
                    time.sleep((due - now) * 1e-9)
                data = rows[sent % len(rows)]
                struct.pack_into('<I', data, 1200,
                                 (sensor0_us + sent * period_ns // 1000) % 3_600_000_000)
                sock.sendto(data, ('127.0.0.1', port))
                sent += 1
            wall = (time.monotonic_ns() - t_start) * 1e-9
            cpu = _cpu_s(node.pid) - cpu0
            thr = {k: v - thr0.get(k, 0.0) for k, v in _thread_cpu_s(node.pid).items()}
        finally:
            node.terminate()
            node.wait(timeout=10)
            sock.close()
        busy = ', '.join(f'{k} {100.0 * v / wall:.1f}' for k, v in
                         sorted(thr.items(), key=lambda kv: -kv[1]) if v > 0)
        print(f'  run {run + 1}: {sent / wall:.0f} packets/s for {wall:.1f} s, load average '
              f'{load:.2f}: {100.0 * cpu / wall:.1f} % of one core (threads %: {busy})')
        results.append(100.0 * cpu / wall)
    print(f'vlp16_driver node (user+system of the whole process, dual return, 10 Hz, '
          f'1508 packets/s): best {min(results):.1f} %, median {np.median(results):.1f} % '
          f'of one core over {repeat} runs of {seconds:.0f} s')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--repeat', type=int, default=20)
    ap.add_argument('--node-seconds', type=float, default=10.0)
    ap.add_argument('--node-repeat', type=int, default=1,
                    help='node runs (the machine is shared: quote the best and the median)')
    ap.add_argument('--node-only', action='store_true', help='skip the decoder timings')
    ap.add_argument('--repo', type=Path, default=REPO,
                    help='checkout whose node runs (e.g. a worktree of an older commit)')
    args = ap.parse_args()
    print(f'load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    if not args.node_only:
        bench_decoders(args.repeat)
    if args.node_seconds > 0:
        bench_node(args.node_seconds, args.node_repeat, args.repo)


if __name__ == '__main__':
    main()
