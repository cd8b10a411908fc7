"""
``cw-safety decode INPUT --out DIR``: a pcap or rosbag2 of VLP-16 data to one PCD per revolution.

INPUT is a classic pcap (UDP 2368 data, 8308 position) or a rosbag2 directory / file (sqlite3
or MCAP) holding velodyne_msgs/msg/VelodyneScan (decoded and cut into revolutions here) or
sensor_msgs/msg/PointCloud2 (written as they are). Files are named
``<index>_<stamp_ns>.pcd``; a progress bar goes to stderr; the effective decoder settings are
written to ``DIR/decode_config.yaml``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Iterator

import numpy as np
from ros_cw_safety.errors import ConfigError, CwSafetyError


class DecodeError(CwSafetyError):
    """The input of ``cw-safety decode`` cannot be decoded."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``cw-safety decode``."""
    parser.add_argument('input', type=Path, help='pcap file or rosbag2 (sqlite3 / MCAP)')
    parser.add_argument('--out', type=Path, required=True, help='output directory for PCDs')
    parser.add_argument('--topic', default=None, help='bag topic (default: the first found)')
    parser.add_argument('--cut-angle-deg', type=float, default=0.0)
    parser.add_argument('--min-range-m', type=float, default=0.4)
    parser.add_argument('--max-range-m', type=float, default=130.0)
    parser.add_argument('--keep-identical-second-return', action='store_true',
                        help='keep dual-return second returns equal to the first')
    parser.add_argument('--skip-partial', action='store_true',
                        help='write only complete revolutions (drop the first and last)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')


class _Progress:
    """A small stderr progress bar (no dependency)."""

    def __init__(self, total: int, enabled: bool, unit: str) -> None:
        self.total, self.enabled, self.unit = max(total, 1), enabled, unit
        self.done = 0
        self._last = 0.0

    def update(self, n: int = 1, extra: str = '') -> None:
        self.done += n
        now = time.monotonic()
        if self.enabled and (now - self._last > 0.1 or self.done >= self.total):
            self._last = now
            frac = min(self.done / self.total, 1.0)
            bar = '#' * int(frac * 30)
            sys.stderr.write(f'\r[{bar:<30}] {frac:6.1%} {self.done}/{self.total} '
                             f'{self.unit} {extra}')
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write('\n')


def _is_pcap(path: Path) -> bool:
    if not path.is_file():
        return False
    with open(path, 'rb') as fh:
        magic = fh.read(4)
    return magic in (b'\xd4\xc3\xb2\xa1', b'\xa1\xb2\xc3\xd4', b'\x4d\x3c\xb2\xa1',
                     b'\xa1\xb2\x3c\x4d', b'\x0a\x0d\x0d\x0a')


def _packet_batches(args: argparse.Namespace, progress_total: list[int]
                    ) -> Iterator[tuple[list[bytes], list[int]]]:
    from ros_cw_safety.velodyne import bag_input, sources

    if _is_pcap(args.input):
        pkts = [p for p in sources.read_pcap(args.input) if p.kind == sources.KIND_DATA]
        progress_total.append(len(pkts))
        for i in range(0, len(pkts), 256):
            chunk = pkts[i:i + 256]
            yield [p.payload for p in chunk], [p.stamp_ns for p in chunk]
        return
    progress_total.append(bag_input.count_messages(args.input, args.topic))
    for payloads, stamps, _ in bag_input.iter_scans(args.input, args.topic):
        yield payloads, stamps


def run(args: argparse.Namespace) -> int:
    """Decode INPUT into DIR; returns the exit code."""
    import yaml
    from ros_cw_safety.velodyne import bag_input
    from ros_cw_safety.velodyne.decoder import Vlp16DecoderConfig
    from ros_cw_safety.velodyne.pcd import write_pcd
    from ros_cw_safety.velodyne.revolution import RevolutionAssembler, RevolutionConfig

    if not args.input.exists():
        msg = f'{args.input}: no such file or directory'
        raise DecodeError(msg)
    try:
        cfg = RevolutionConfig(
            cut_angle_deg=args.cut_angle_deg,
            decoder=Vlp16DecoderConfig(
                min_range_m=args.min_range_m, max_range_m=args.max_range_m,
                drop_identical_second_return=not args.keep_identical_second_return))
    except ConfigError as err:
        raise DecodeError(str(err)) from err
    args.out.mkdir(parents=True, exist_ok=True)
    show = not args.no_progress
    written = 0
    if not _is_pcap(args.input) and bag_input.bag_kind(args.input, args.topic) == 'cloud':
        bar = _Progress(bag_input.count_messages(args.input, args.topic), show, 'clouds')
        for i, (pts, stamp) in enumerate(bag_input.iter_clouds(args.input, args.topic)):
            write_pcd(args.out / f'{i:06d}_{stamp}.pcd', pts)
            written += 1
            bar.update()
        bar.close()
        print(f'wrote {written} PCD files to {args.out}')
        return 0
    (args.out / 'decode_config.yaml').write_text(yaml.safe_dump(dataclasses.asdict(cfg)))
    asm = RevolutionAssembler(cfg)
    total: list[int] = []
    bar: _Progress | None = None

    def emit(revs: list) -> None:
        nonlocal written
        for rev in revs:
            if rev is None or (args.skip_partial and not rev.complete):
                continue
            write_pcd(args.out / f'{written:06d}_{rev.stamp_ns}.pcd', rev.points)
            written += 1

    for payloads, stamps in _packet_batches(args, total):
        if bar is None:
            bar = _Progress(total[0], show, 'packets' if _is_pcap(args.input) else 'scans')
        emit(asm.push(payloads if isinstance(payloads, np.ndarray) else list(payloads),
                      np.asarray(stamps, np.int64)))
        bar.update(len(payloads) if _is_pcap(args.input) else 1, f'{written} revolutions')
    emit([asm.flush()])
    if bar is not None:
        bar.close()
    st = asm.stats
    print(f'wrote {written} PCD files to {args.out} ({st.valid_packets} packets, '
          f'{st.malformed_packets} malformed, {st.lost_packets} lost, {st.points} points)')
    if st.unexpected_products:
        ids = ', '.join(f'0x{p:02x}' for p in sorted(st.unexpected_products))
        print(f'warning: unexpected product byte {ids}; decoded with the VLP-16 layout',
              file=sys.stderr)
    return 0
