"""Packet sources: the UDP reader's batches (sizes, filter, kernel stamps) and pcap replay."""

from __future__ import annotations

import socket
import time

import numpy as np
from ros_cw_safety.velodyne import vlp16
from ros_cw_safety.velodyne.revolution import RevolutionAssembler
from ros_cw_safety.velodyne.sources import KIND_DATA, PcapSource, UdpSource, read_pcap


def _read_until(src: UdpSource, n: int, timeout_s: float = 5.0):
    payloads, stamps, ok, positions = [], [], [], []
    deadline = time.monotonic() + timeout_s
    while sum(len(p) for p in payloads) < n and time.monotonic() < deadline:
        data, pos = src.read(0.05)
        payloads.append(data.payloads.copy())  # (the arrays are reused by the next read)
        stamps.append(data.stamps_ns.copy())
        ok.append(data.size_ok.copy())
        positions += pos
    return np.concatenate(payloads), np.concatenate(stamps), np.concatenate(ok), positions


def test_udp_reads_come_as_one_array_with_kernel_stamps_and_wrong_sizes_marked() -> None:
    src = UdpSource('127.0.0.1', 0, 0)
    port = src._data.getsockname()[1]
    try:
        assert src.granted_buffer_bytes > 0 and src.kernel_timestamps
        good = bytes(range(256)) * 4 + bytes(182)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t0 = time.time_ns()
        for payload in (good, good[:1000], good + b'xyz', good):
            tx.sendto(payload, ('127.0.0.1', port))
        tx.close()
        payloads, stamps, ok, _ = _read_until(src, 4)
        assert payloads.shape == (4, vlp16.DATA_PACKET_SIZE)
        assert ok.tolist() == [True, False, False, True]
        assert bytes(payloads[0]) == good and bytes(payloads[3]) == good
        assert not payloads[1, 1000:].any()  # a short one is zero-filled
        assert np.all((stamps >= t0) & (stamps < t0 + 5_000_000_000))
        assert src.stats()['truncated'] == 1
        # the assembler counts the two as malformed, wrong size
        asm = RevolutionAssembler()
        asm.push(payloads, stamps, size_ok=ok)
        assert asm.stats.malformed_by_reason.get('wrong size') == 2
    finally:
        src.close()


def test_udp_source_ip_filter_drops_other_senders() -> None:
    src = UdpSource('127.0.0.1', 0, 0, sensor_ip='192.0.2.1')
    port = src._data.getsockname()[1]
    try:
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(3):
            tx.sendto(bytes(vlp16.DATA_PACKET_SIZE), ('127.0.0.1', port))
        tx.close()
        deadline = time.monotonic() + 5.0
        while src.stats()['filtered'] < 3 and time.monotonic() < deadline:
            assert src.read(0.05)[0].n == 0
        assert src.stats()['filtered'] == 3
    finally:
        src.close()


def test_pcap_replay_as_fast_as_possible_loops_with_increasing_stamps(shared_data) -> None:
    path = shared_data / 'vlp16_strongest.pcap'
    n_data = sum(p.kind == KIND_DATA for p in read_pcap(path))
    src = PcapSource(path, rate=0.0, loop=True)
    stamps, n_pos = [], 0
    while src.stats()['loops'] < 2:
        data, pos = src.read(0.05)
        stamps.append(data.stamps_ns.copy())
        n_pos += len(pos)
    stamps = np.concatenate(stamps)
    assert stamps.size >= 2 * n_data and n_pos >= 2 * 16
    assert np.all(np.diff(stamps[:2 * n_data]) > 0)  # the second pass continues in time
    assert not src.finished


def test_pcap_replay_at_recorded_speed_takes_the_recording_time_and_finishes(
        shared_data) -> None:
    path = shared_data / 'vlp16_strongest.pcap'
    pkts = list(read_pcap(path))
    length_s = (pkts[-1].stamp_ns - pkts[0].stamp_ns) * 1e-9
    src = PcapSource(path, rate=2.0)
    t0, n = time.monotonic(), 0
    while not src.finished:
        n += src.read(0.05)[0].n
    elapsed = time.monotonic() - t0
    assert n == sum(p.kind == KIND_DATA for p in pkts)
    assert length_s / 2 * 0.8 < elapsed < length_s / 2 + 1.0
