"""Revolution assembly (cut, loss, reorder, rates) and the sensor clock mapping."""

from __future__ import annotations

import numpy as np
import pytest
from ros_cw_safety.points import POINT_DTYPE
from ros_cw_safety.velodyne.clock import HOUR_US, SensorClock
from ros_cw_safety.velodyne.revolution import CutWatch, RevolutionAssembler, RevolutionConfig
from velodyne_test_packets import stream

HOST0_NS = 1_700_000_000_000_000_000


def _push_all(asm, pkts, batch=1, latency_ns=200_000):
    revs = []
    for i in range(0, len(pkts), batch):
        chunk = pkts[i:i + batch]
        revs += asm.push([p for p, _ in chunk],
                         [HOST0_NS + t * 1000 + latency_ns for _, t in chunk])
    return revs


def _azimuth(points):
    return np.degrees(np.arctan2(-points['y'], points['x'])) % 360.0


@pytest.mark.parametrize('batch', [1, 7, 400])
def test_revolutions_are_cut_at_the_azimuth_wrap_with_full_coverage(batch) -> None:
    pkts = stream(200, rpm=600.0, start_deg=100.0)  # 2.6 turns, single return
    revs = _push_all(RevolutionAssembler(), pkts, batch)
    assert [r.complete for r in revs] == [False, True]
    full = revs[1]
    assert full.n_points == pytest.approx(360.0 / 0.2 * 16, rel=0.01)
    assert full.azimuth_coverage_deg > 359.0
    az = _azimuth(full.points)
    assert az[0] < 0.3 and az[-1] > 359.7
    assert np.all(np.diff(full.points['time']) >= 0)
    assert full.rpm == pytest.approx(600.0, rel=0.01)
    # many pushed chunks are joined without losing POINT_DTYPE's padding (itemsize 24)
    assert all(r.points.dtype == POINT_DTYPE for r in revs)


def test_cut_angle_moves_the_cut() -> None:
    pkts = stream(200, rpm=600.0, start_deg=0.0)
    revs = _push_all(RevolutionAssembler(RevolutionConfig(cut_angle_deg=90.0)), pkts, 10)
    full = [r for r in revs if r.complete][0]
    az = _azimuth(full.points)
    assert 90.0 <= az[0] < 90.3
    assert 89.7 < az[-1] < 90.0


@pytest.mark.parametrize('rpm', [300.0, 1200.0])
def test_rotation_rates_from_300_to_1200_rpm_are_measured(rpm) -> None:
    n = int(2.5 * 60.0 / rpm / 1.327104e-3)
    revs = _push_all(RevolutionAssembler(), stream(n, rpm=rpm, start_deg=10.0), 5)
    full = [r for r in revs if r.complete]
    assert len(full) == 1
    assert full[0].rpm == pytest.approx(rpm, rel=0.01)
    assert full[0].azimuth_coverage_deg > 358.0


def test_one_lost_packet_is_counted_and_the_cut_still_holds() -> None:
    pkts = stream(200, rpm=600.0, start_deg=100.0)
    del pkts[120]
    asm = RevolutionAssembler()
    revs = _push_all(asm, pkts, 3)
    assert asm.stats.lost_packets == 1
    assert sum(r.lost_packets for r in revs) + (asm.flush().lost_packets) == 1
    assert revs[1].complete


def test_reordered_packets_are_neither_lost_nor_late_and_keep_firing_order() -> None:
    pkts = stream(200, rpm=600.0, start_deg=100.0)
    ref = _push_all(RevolutionAssembler(), pkts, 1)
    pkts[100], pkts[101] = pkts[101], pkts[100]
    asm = RevolutionAssembler()
    revs = _push_all(asm, pkts, 1)
    assert asm.stats.lost_packets == 0 and asm.stats.late_packets == 0
    assert revs[1].n_points == ref[1].n_points
    assert np.all(np.diff(revs[1].points['time']) >= 0)


def test_a_packet_late_across_the_cut_is_dropped_and_counted() -> None:
    pkts = stream(200, rpm=600.0, start_deg=100.0)
    # the last packet before the wrap arrives after the first packets of the next turn
    t_wrap = next(i for i in range(1, 200) if _first_az(pkts[i]) < _first_az(pkts[i - 1]))
    late = pkts.pop(t_wrap - 1)
    pkts.insert(t_wrap + 2, late)
    asm = RevolutionAssembler()
    _push_all(asm, pkts, 1)
    assert asm.stats.late_packets == 1
    assert asm.stats.lost_packets == 0


def _first_az(pkt):
    return int.from_bytes(pkt[0][2:4], 'little')


def test_dual_return_stream_runs_at_1508_packets_per_second_of_sensor_time() -> None:
    pkts = stream(400, rpm=600.0, start_deg=5.0, dual=True)
    asm = RevolutionAssembler()
    revs = _push_all(asm, pkts, 15)
    full = [r for r in revs if r.complete][0]
    assert full.n_packets == pytest.approx(151, abs=1)
    assert full.rpm == pytest.approx(600.0, rel=0.01)
    assert full.n_points == pytest.approx(2 * 1800 * 16, rel=0.01)
    assert asm.stats.lost_packets == 0


def test_revolution_stamp_is_the_host_time_of_its_first_point() -> None:
    # a sensor synchronised to the host (as the simulator is): us past the host's hour
    host0_us = HOST0_NS // 1000
    pkts = stream(200, rpm=600.0, start_deg=100.0, t0_us=host0_us % HOUR_US)
    asm = RevolutionAssembler()
    rng = np.random.default_rng(1)
    revs = []
    for p, t in pkts:
        sent_ns = (host0_us - host0_us % HOUR_US + t) * 1000
        revs += asm.push(p, sent_ns + 100_000 + int(rng.exponential(300_000)))  # jitter
    full = revs[1]
    # the sensor crosses the cut 260 deg after the first packet: 72.222 ms at 600 rpm; the
    # stamp adds the smallest transport delay (100 us) and at most a firing's rounding
    expected_ns = HOST0_NS + int(260.0 / 3600.0 * 1e9) + 100_000
    assert abs(full.stamp_ns - expected_ns) < 150_000
    assert full.stamp_ns == full.first_point_ns
    assert full.points['time'][0] == 0.0


def test_clock_mapping_survives_hour_rollover_filters_jitter_and_reports_jumps() -> None:
    clock = SensorClock()
    rng = np.random.default_rng(0)
    # 2 s of packets straddling the top of the hour; true offset 12.345 ms
    sensor_us = (HOUR_US - 1_000_000 + np.arange(0, 2_000_000, 1327)) % HOUR_US
    unwrapped = HOUR_US - 1_000_000 + np.arange(0, 2_000_000, 1327)
    recv = unwrapped * 1000 + 12_345_000 + rng.exponential(200_000, sensor_us.size).astype(
        np.int64) + 50_000
    host = np.concatenate([clock.map(sensor_us[i:i + 20], recv[i:i + 20])
                           for i in range(0, sensor_us.size, 20)])
    assert clock.rollovers == 1 and clock.jumps == 0 and clock.state == 'locked'
    err = host - (unwrapped * 1000 + 12_345_000)
    assert np.all(np.diff(host) > 0)
    assert np.abs(err[200:]).max() < 100_000  # jitter up to ms filtered to < 0.1 ms
    # the sensor re-synchronises: its clock steps 3 s back; larger delays could be a
    # congested link, so the jump is confirmed after 1 s ('suspect' meanwhile)
    more_s = sensor_us[-1] + 1327 + np.arange(0, 1_500_000, 1327) - 3_000_000
    more_r = recv[-1] + 1_327_000 + np.arange(0, 1_500_000, 1327) * 1000
    mapped = clock.map(more_s[:100], more_r[:100])
    assert clock.state == 'suspect' and clock.jumps == 0
    mapped = np.concatenate([clock.map(more_s[i:i + 20], more_r[i:i + 20])
                             for i in range(100, more_s.size, 20)])
    assert clock.jumps == 1 and clock.state == 'locked'
    assert abs(int(mapped[-1]) - int(more_r[-1])) < 1_000_000


def test_cut_watch_pushing_once_a_revolution_gives_the_same_revolutions_as_every_packet() -> None:
    pkts = stream(700, rpm=600.0, start_deg=200.0, dual=True)  # 4.6 turns of dual return
    payloads = np.stack([np.frombuffer(p, np.uint8) for p, _ in pkts])
    stamps = np.array([HOST0_NS + t * 1000 for _, t in pkts], np.int64)
    reference = RevolutionAssembler().push(payloads, stamps)
    watch, asm, revs, start, pushes = CutWatch(), RevolutionAssembler(), [], 0, 0
    for a in range(0, len(pkts), 30):  # 20 ms reads
        if watch.passes_cut(payloads[a:a + 30]):
            revs += asm.push(payloads[start:a + 30], stamps[start:a + 30])
            start, pushes = a + 30, pushes + 1
    assert pushes == len(revs) == len(reference) == 5  # the first one partial
    for got, want in zip(revs, reference, strict=True):
        assert got.stamp_ns == want.stamp_ns and got.n_packets == want.n_packets
        np.testing.assert_array_equal(got.points.view(np.uint8), want.points.view(np.uint8))
    # a packet arriving late across the cut is no wrap; after reset the next batch starts afresh
    w = CutWatch(90.0)
    before, after = payloads[[0]].copy(), payloads[[1]].copy()
    before[0, 2:4] = np.array([8990], '<u2').view(np.uint8)  # 89.9 deg: just before the cut
    after[0, 2:4] = np.array([9010], '<u2').view(np.uint8)
    assert not w.passes_cut(before) and w.passes_cut(after)
    assert not w.passes_cut(before)  # 0.2 deg back: reordered, not a turn
    w.reset()
    assert not w.passes_cut(after)
