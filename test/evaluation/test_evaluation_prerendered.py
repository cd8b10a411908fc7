"""Pre-rendered runs: the simulator's files moved onto the host clock and sent in real time."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import numpy as np
from ros_cw_safety.evaluation import prerendered as pr
from ros_cw_safety.evaluation import runner
from ros_cw_safety.velodyne import vlp16


def _render(tmp_path, duration: str = '0.5') -> None:
    cmd = [sys.executable, '-m', 'ros_cw_safety.cli', 'sim', '--scenario', 'fixed_site',
           '--duration', duration, '--udp', '127.0.0.1:9']
    render, _ = runner.prerender_commands(cmd, tmp_path, tmp_path / 'truth.jsonl')
    assert '--udp' not in render and render[-2:] == ['--t0-ns', '0']
    subprocess.run(render, check=True, capture_output=True, timeout=120)


def test_shifting_moves_packet_time_by_whole_microseconds_past_the_hour() -> None:
    p = np.zeros((2, vlp16.DATA_PACKET_SIZE), np.uint8)
    off = vlp16.TIMESTAMP_OFFSET
    p[:, off:off + 4] = np.array([5, pr.HOUR_US - 10], '<u4').view(np.uint8).reshape(2, 4)
    pr.shift_packets(p, 20_000)
    got = p[:, off:off + 4].copy().view('<u4').reshape(-1)
    assert got.tolist() == [25, 10]  # the second one wraps past the hour


def test_sent_packets_carry_the_host_time_the_truth_says(tmp_path) -> None:
    _render(tmp_path)
    payloads, capture = pr.read_pcap(tmp_path / 'sim.pcap')
    assert payloads.shape[1] == vlp16.DATA_PACKET_SIZE and len(capture) == len(payloads)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(('127.0.0.1', 0))
    rx.settimeout(5.0)
    port = rx.getsockname()[1]
    proc = subprocess.Popen(
        [sys.executable, '-m', 'ros_cw_safety.evaluation.prerendered', '--pcap',
         str(tmp_path / 'sim.pcap'), '--truth-in', str(tmp_path / 'truth_t0.jsonl'),
         '--truth-out', str(tmp_path / 'truth.jsonl'), '--udp', f'127.0.0.1:{port}',
         '--lead-s', '0.3'], stdout=subprocess.PIPE, text=True)
    first = rx.recv(2048)
    t_rx = time.time_ns()
    n = 1
    try:
        while n < len(payloads):
            rx.recv(2048)
            n += 1
    finally:
        out, _ = proc.communicate(timeout=10)
    assert n == len(payloads)
    assert 'late packets' in out
    truth = [json.loads(line) for line in (tmp_path / 'truth.jsonl').read_text().splitlines()]
    t0 = next(r for r in truth if r.get('event') == 'sim_start')['t0_ns']
    revs = [r for r in truth if 'objects' in r]
    assert revs[0]['stamp_ns'] == t0
    # The first packet left when its revolution was due (its last firing + transfer).
    assert abs(t_rx - t0) < 50_000_000
    us = int(np.frombuffer(first[vlp16.TIMESTAMP_OFFSET:vlp16.TIMESTAMP_OFFSET + 4], '<u4')[0])
    assert abs(us - (t0 // 1000) % pr.HOUR_US) < 2_000  # first firing, µs past the hour
