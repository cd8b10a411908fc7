"""The real recordings in ../shared/data as revolutions, through the project's own decoder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from ros_cw_safety.velodyne import bag_input
from ros_cw_safety.velodyne.revolution import RevolutionAssembler, RevolutionConfig
from ros_cw_safety.velodyne.sources import KIND_DATA, read_pcap


def _complete(asm: RevolutionAssembler, revs: list) -> list[tuple[np.ndarray, int]]:
    tail = asm.flush()
    if tail is not None:
        revs.append(tail)
    return [(r.points, r.stamp_ns) for r in revs if r.complete]


def pcap_revolutions(shared_data: Path) -> list[tuple[np.ndarray, int]]:
    """Complete revolutions (points, stamp_ns) of the outdoor strongest-return pcap."""
    asm = RevolutionAssembler(RevolutionConfig())
    revs: list = []
    for pkt in read_pcap(shared_data / 'vlp16_strongest.pcap'):
        if pkt.kind == KIND_DATA:
            revs += asm.push(pkt.payload, pkt.stamp_ns)
    out = _complete(asm, revs)
    if not out:
        # The pcap holds one revolution and a bit: take the longest partial one.
        asm = RevolutionAssembler(RevolutionConfig())
        revs = []
        for pkt in read_pcap(shared_data / 'vlp16_strongest.pcap'):
            if pkt.kind == KIND_DATA:
                revs += asm.push(pkt.payload, pkt.stamp_ns)
        tail = asm.flush()
        revs += [tail] if tail is not None else []
        best = max(revs, key=lambda r: r.points.shape[0])
        out = [(best.points, best.stamp_ns)]
    return out


def bag_revolutions(shared_data: Path) -> list[tuple[np.ndarray, int]]:
    """Complete revolutions (points, stamp_ns) of the indoor dual-return bag."""
    asm = RevolutionAssembler(RevolutionConfig())
    revs: list = []
    for data, stamp in bag_input.iter_packets(shared_data / 'vlp16_dual_nebula'):
        revs += asm.push(data, stamp)
    return _complete(asm, revs)
