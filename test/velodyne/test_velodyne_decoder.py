"""The VLP-16 decoder on the real recordings, against velodyne-decoder, and on edge cases."""

from __future__ import annotations

import numpy as np
import pytest
import velodyne_decoder as vd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from ros_cw_safety.points import (
    POINT_DTYPE,
    RETURN_LAST,
    RETURN_SECOND_STRONGEST,
    RETURN_STRONGEST,
    xyz,
)
from ros_cw_safety.velodyne import vlp16
from ros_cw_safety.velodyne.bag_input import iter_scans
from ros_cw_safety.velodyne.decoder import (
    REASON_AZIMUTH,
    REASON_FLAG,
    REASON_RETURN_MODE,
    REASON_SIZE,
    Vlp16Decoder,
    Vlp16DecoderConfig,
)
from ros_cw_safety.velodyne.revolution import RevolutionAssembler
from ros_cw_safety.velodyne.sources import KIND_DATA, read_pcap
from scipy.spatial import cKDTree
from velodyne_test_packets import DUAL, packet

# The peer's defaults, so both keep the same points.
PEER_RANGE = Vlp16DecoderConfig(min_range_m=0.1, max_range_m=200.0)


def _pcap_packets(shared_data):
    return [p for p in read_pcap(shared_data / 'vlp16_strongest.pcap') if p.kind == KIND_DATA]


def _peer_stream(packets):
    """velodyne-decoder on the same packets (product byte 0x21 patched: it refuses it)."""
    dec = vd.StreamDecoder(vd.Config(model=vd.Model.VLP16))
    clouds = []
    for p in packets:
        data = bytearray(p.payload)
        data[vlp16.PRODUCT_ID_OFFSET] = vlp16.PRODUCT_VLP16
        res = dec.decode(p.stamp_ns * 1e-9, data, True)
        if res is not None:
            clouds.append(res[1])
    clouds.append(dec.finish(True)[1])
    return np.concatenate(clouds)


def _agreement(ours, peer):
    d, _ = cKDTree(xyz(ours)).query(xyz(peer))
    return float(np.mean(d < 0.01)), float(np.median(d))


def test_strongest_pcap_agrees_with_velodyne_decoder_point_by_point(shared_data) -> None:
    pkts = _pcap_packets(shared_data)
    assert len(pkts) == 84
    ours = Vlp16Decoder(PEER_RANGE).decode_bytes([p.payload for p in pkts],
                                                 [p.stamp_ns for p in pkts]).points
    peer = _peer_stream(pkts)
    assert ours.size == peer.size == 19579
    share, median = _agreement(ours, peer)
    # Measured: 99.82 % within 1 cm, median 0.43 mm. The rest (ranges 29-94 m) comes from the
    # azimuth: the peer interpolates with the packet's mean rotation rate and rounds to 0.01
    # deg; we interpolate each block over its own gap to the next block (the manual's way).
    assert share >= 0.995
    assert median < 0.001
    np.testing.assert_array_equal(ours['ring'], peer['ring'])
    np.testing.assert_array_equal(ours['intensity'], peer['intensity'])


def test_dual_bag_agrees_with_velodyne_decoder_point_by_point(shared_data) -> None:
    dec = Vlp16Decoder(PEER_RANGE)
    peer_dec = vd.ScanDecoder(vd.Config(model=vd.Model.VLP16))
    for payloads, stamps, _ in iter_scans(shared_data / 'vlp16_dual_nebula'):
        assert payloads.shape[0] >= 150
        ours = dec.decode(payloads, stamps).points
        pv = vd.PacketVector()
        for row, s in zip(payloads, stamps, strict=True):
            pv.append(vd.VelodynePacket(s * 1e-9, row.tobytes()))
        peer = peer_dec.decode(pv, True)[1]
        # Identical second returns dropped on both sides: the same number of points.
        assert ours.size == peer.size
        share, median = _agreement(ours, peer)
        assert share == 1.0  # measured 100 %, median 0.10 mm
        assert median < 0.0005
        # Return types: the peer marks a merged pair BOTH (3) and a second return
        # STRONGEST; ours marks the kept first return LAST and tells a second return weaker
        # than the first (the last was the strongest) as SECOND_STRONGEST.
        n_peer_second = int(np.count_nonzero(peer['return_type'] == 1))
        n_ours_second = int(np.count_nonzero(np.isin(ours['return_type'],
                                                     [RETURN_STRONGEST,
                                                      RETURN_SECOND_STRONGEST])))
        assert n_peer_second == n_ours_second


def test_vertical_offset_correction_is_the_manuals_table_and_the_peer_applies_it(
        shared_data) -> None:
    pkts = _pcap_packets(shared_data)
    args = ([p.payload for p in pkts], [p.stamp_ns for p in pkts])
    on = Vlp16Decoder(PEER_RANGE).decode_bytes(*args).points
    off = Vlp16Decoder(Vlp16DecoderConfig(min_range_m=0.1, max_range_m=200.0,
                                          vertical_offset_correction=False)).decode_bytes(
        *args).points
    laser_of_ring = np.argsort(vlp16.LASER_RING)
    expected = vlp16.LASER_VERTICAL_CORRECTION_MM[laser_of_ring[on['ring']]] * 1e-3
    np.testing.assert_allclose(on['z'] - off['z'], expected, atol=2e-6)
    peer = _peer_stream(pkts)
    assert np.abs(on['z'] - peer['z']).max() < 1e-4


def test_real_recordings_hold_physical_invariants(shared_data) -> None:
    cfg = Vlp16DecoderConfig(min_range_m=0.4, max_range_m=130.0)
    from ros_cw_safety.velodyne.revolution import RevolutionConfig

    for source in ('pcap', 'bag'):
        asm = RevolutionAssembler(RevolutionConfig(decoder=cfg))
        revs = []
        if source == 'pcap':
            pk = _pcap_packets(shared_data)
            revs += asm.push([p.payload for p in pk], [p.stamp_ns for p in pk])
        else:
            for payloads, stamps, _ in iter_scans(shared_data / 'vlp16_dual_nebula'):
                revs += asm.push(payloads, stamps)
        revs.append(asm.flush())
        assert sum(r.complete for r in revs) == (3 if source == 'bag' else 0)
        for rev in revs:
            pts = rev.points
            assert pts['ring'].max() <= 15
            if rev.n_points > 1000:  # (the bag ends 1 deg past a cut: a 40-point tail)
                # The bag's -15 deg laser (ring 0) returns nothing at all (the peer agrees:
                # same point count); every other ring is there.
                rings = set(np.unique(pts['ring']).tolist())
                assert rings == (set(range(16)) if source == 'pcap' else set(range(1, 16)))
            r = np.linalg.norm(xyz(pts), axis=1)
            assert r.min() >= 0.4 - 0.02 and r.max() <= 130.0 + 0.02
            assert 0 < r.max() and (source == 'pcap' and r.max() > 50 or r.max() < 20)
            az = np.degrees(np.arctan2(-pts['y'], pts['x'])) % 360.0
            # per ring the azimuth only increases through the revolution (within 0.05 deg of
            # azimuth-encoder jitter), and time too
            for ring in range(16):
                a = np.unwrap(np.radians(az[pts['ring'] == ring]))
                assert np.all(np.diff(np.degrees(a)) > -0.05)
            assert np.all(np.diff(pts['time']) >= 0)
            assert pts['time'][0] == 0.0
            if source == 'bag' and rev.complete:
                assert rev.n_points > 14000
                assert 358.0 < rev.azimuth_coverage_deg <= 360.0
                assert 590.0 < rev.rpm < 610.0
        if source == 'bag':
            # dual pairs: a second return shares ring and time with its firing's first (last)
            # return, which is never the nearer one; identical pairs were dropped. (Measured:
            # 13 of 193 second returns of a revolution come with an empty first block.)
            dec = Vlp16Decoder(PEER_RANGE)
            for payloads, stamps, _ in iter_scans(shared_data / 'vlp16_dual_nebula'):
                out = dec.decode(payloads, stamps)
                pts, t = out.points, out.point_time_ns
                rng = np.linalg.norm(xyz(pts), axis=1)
                second = pts['return_type'] != RETURN_LAST
                keys_first = zip(pts['ring'][~second].tolist(), t[~second].tolist(),
                                 strict=True)
                firsts = dict(zip(keys_first, rng[~second].tolist(), strict=True))
                pairs = [(firsts.get(k), r) for k, r in
                         zip(zip(pts['ring'][second].tolist(), t[second].tolist(), strict=False),
                             rng[second].tolist(), strict=False)]
                paired = [(f, r) for f, r in pairs if f is not None]
                assert len(paired) >= 0.85 * len(pairs) > 0
                assert all(f > r for f, r in paired)
                assert second.sum() < 0.05 * (~second).sum()  # indoor: mostly one echo


def test_one_laser_packet_decodes_to_its_ring_range_and_azimuth() -> None:
    dist = np.zeros((12, 32), int)
    dist[0, 1] = 5000  # laser 1 (+1 deg, ring 8) of block 0, 10 m
    pkt = packet([9000 + 40 * b for b in range(12)], dist)
    out = Vlp16Decoder().decode_bytes([pkt], [1_000_000_000])
    assert out.points.size == 1
    p = out.points[0]
    assert p['ring'] == 8
    r = np.sqrt(p['x'] ** 2 + p['y'] ** 2 + (p['z'] + 0.0007) ** 2)
    assert r == pytest.approx(10.0, abs=1e-4)
    # 90 deg clockwise from the front is -y (REP 103); interpolated by 2.304 us of 110.592
    assert p['y'] < -9.9 and abs(p['x']) < 0.05
    assert out.azimuth_deg[0] == pytest.approx(90.0 + 0.4 * 2.304 / 110.592, abs=1e-4)
    assert out.point_time_ns[0] == 1_000_000_000 + 2304


def test_azimuth_wrap_inside_a_packet_interpolates_across_zero() -> None:
    dist = np.full((12, 32), 5000)
    az = [(35900 + 40 * b) % 36000 for b in range(12)]
    out = Vlp16Decoder().decode_bytes([packet(az, dist)], [0])
    assert out.points.size == 384
    assert np.all((out.azimuth_deg >= 0) & (out.azimuth_deg < 360))
    unwrapped = np.unwrap(np.radians(out.azimuth_deg))
    assert np.all(np.diff(unwrapped) >= 0)
    span = np.degrees(unwrapped[-1] - unwrapped[0])
    assert span == pytest.approx(11 * 0.4 + 0.4 * 0.8125, abs=0.01)


def test_bad_flag_truncated_and_unknown_mode_packets_are_counted_and_dropped() -> None:
    dist = np.full((12, 32), 5000)
    good = packet([40 * b for b in range(12)], dist)
    flags = [b'\xff\xee'] * 12
    flags[7] = b'\xff\xdd'
    bad_flag = packet([40 * b for b in range(12)], dist, flags=flags)
    bad_mode = packet([40 * b for b in range(12)], dist, mode=0x99)
    out = Vlp16Decoder().decode_bytes([good, bad_flag, good[:1000], bad_mode, good + b'x'],
                                      [0, 1, 2, 3, 4])
    assert out.packets['reason'].tolist() == [0, REASON_FLAG, REASON_SIZE,
                                              REASON_RETURN_MODE, REASON_SIZE]
    assert out.n_valid == 1 and out.n_malformed == 4
    assert out.points.size == 384
    assert np.all(out.point_packet == 0)


def test_dual_packet_keeps_both_returns_and_drops_identical_second() -> None:
    dist = np.full((12, 32), 5000)
    refl = np.full((12, 32), 50)
    dist[1::2, :16] = 6000  # differing second return on the first firing sequence
    refl[1::2, :8] = 10  # weaker than the first: the last return was the strongest
    pkt = packet([40 * (b // 2) for b in range(12)], dist, refl, mode=DUAL)
    kept = Vlp16Decoder().decode_bytes([pkt], [0]).points
    assert kept.size == 6 * 32 + 6 * 16
    types = np.bincount(kept['return_type'], minlength=4)
    assert types[RETURN_LAST] == 192
    assert types[RETURN_SECOND_STRONGEST] == 6 * 8 and types[RETURN_STRONGEST] == 6 * 8
    both = Vlp16Decoder(Vlp16DecoderConfig(drop_identical_second_return=False)).decode_bytes(
        [pkt], [0]).points
    assert both.size == 384
    # a pair is one firing: same time, adjacent in the output
    assert np.all(both['time'][0::2] == both['time'][1::2])


def test_range_and_field_of_view_crop() -> None:
    dist = np.tile(np.arange(32) * 1000 + 100, (12, 1))  # 0.2 .. 62.2 m
    pkt = packet([b * 3000 for b in range(12)], dist)  # blocks all around the circle
    out = Vlp16Decoder(Vlp16DecoderConfig(min_range_m=1.0, max_range_m=30.0, fov_min_deg=300.0,
                                          fov_max_deg=60.0)).decode_bytes([pkt], [0])
    r = np.linalg.norm(xyz(out.points), axis=1)
    assert r.min() >= 0.99 and r.max() <= 30.02
    assert np.all((out.azimuth_deg >= 300.0) | (out.azimuth_deg <= 60.0))
    assert out.points.size > 0


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.binary(min_size=0, max_size=1300), min_size=1, max_size=12),
       st.lists(st.integers(0, 1205), max_size=40), st.binary(min_size=40, max_size=40))
def test_random_and_corrupted_packets_never_raise(blobs, positions, noise) -> None:
    # random blobs, plus a real-looking packet with random bytes written into it
    base = bytearray(packet([40 * b for b in range(12)], np.full((12, 32), 5000)))
    for i, pos in enumerate(positions):
        base[pos] = noise[i % len(noise)]
    payloads = [*blobs, bytes(base), bytes(np.random.default_rng(len(blobs)).integers(
        0, 256, 1206, dtype=np.uint8))]
    dec = Vlp16Decoder()
    out = dec.decode_bytes(payloads, list(range(len(payloads))))
    assert out.packets.size == len(payloads)
    assert np.all(np.isfinite(xyz(out.points)))
    asm = RevolutionAssembler()
    asm.push(payloads, np.arange(len(payloads)) * 1_000_000)
    asm.flush()
    assert asm.stats.packets == len(payloads)


def _random_packets(rng: np.random.Generator, n: int) -> np.ndarray:
    """
    ``n`` hostile 1206-byte packets: a quarter pure noise, the rest VLP-16-shaped (valid flags)
    with random distances, reflectivities, azimuths (also >= 360 deg, out of order), return
    modes and products, then random bytes overwritten anywhere (flags included).
    """
    out = rng.integers(0, 256, (n, vlp16.DATA_PACKET_SIZE), dtype=np.uint8)
    shaped = rng.random(n) >= 0.25
    sh = out[shaped]  # (a copy: written back below)
    blocks = sh[:, :1200].reshape(-1, 12, 100)
    blocks[:, :, 0], blocks[:, :, 1] = 0xFF, 0xEE
    m = blocks.shape[0]
    kind = rng.integers(0, 3, m)  # azimuths: turning, random below 360 deg, anything
    start = rng.integers(0, 36000, m)[:, None]
    az = np.where(kind[:, None] == 0, (start + rng.integers(0, 60, (m, 1)) * np.arange(12))
                  % 36000, rng.integers(0, np.where(kind == 1, 36000, 65536)[:, None], (m, 12)))
    blocks[:, :, 2:4] = az.astype('<u2').view(np.uint8).reshape(m, 12, 2)
    modes = np.array([0x37, 0x38, 0x39, 0x00, 0xFF], np.uint8)
    sh[:, 1204] = modes[rng.integers(0, modes.size, m)]
    out[shaped] = sh
    # random corruption: ~3 bytes per packet, anywhere
    rows = rng.integers(0, n, 3 * n)
    out[rows, rng.integers(0, vlp16.DATA_PACKET_SIZE, 3 * n)] = rng.integers(0, 256, 3 * n)
    return out


def test_thousands_of_random_and_corrupted_packets_decode_without_escaping_errors() -> None:
    rng = np.random.default_rng(7)
    n = 4000
    payloads = _random_packets(rng, n)
    cfg = Vlp16DecoderConfig(min_range_m=0.4, max_range_m=130.0)
    out = Vlp16Decoder(cfg).decode(payloads, np.arange(n, dtype=np.int64) * 663_552)
    info = out.packets
    # many decode (valid flags and mode), the rest are counted with a reason
    assert 0.15 * n < out.n_valid < 0.8 * n  # (measured 1099 of 4000)
    assert set(np.unique(info['reason'][~info['valid']]).tolist()) <= {
        REASON_FLAG, REASON_RETURN_MODE, REASON_AZIMUTH}
    assert int(info['n_points'].sum()) == out.points.size > 100_000
    pts = out.points
    r = np.linalg.norm(xyz(pts), axis=1)
    assert np.all(np.isfinite(xyz(pts))) and r.min() >= 0.38 and r.max() <= 130.02
    assert pts['ring'].max() <= 15
    assert set(np.unique(pts['return_type']).tolist()) <= {
        RETURN_STRONGEST, RETURN_LAST, RETURN_SECOND_STRONGEST}
    assert np.all((out.azimuth_deg >= 0.0) & (out.azimuth_deg < 360.0))
    assert np.all(info['valid'][out.point_packet])
    # and through the assembler, with receive times that jitter, stall and jump back
    recv = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(-2_000_000, 5_000_000, n))
    asm = RevolutionAssembler()
    revs = []
    for a in range(0, n, 151):
        revs += asm.push(payloads[a:a + 151], recv[a:a + 151])
    tail = asm.flush()
    revs += [tail] if tail is not None else []
    assert asm.stats.packets == n and asm.stats.valid_packets == out.n_valid
    assert sum(rev.n_points for rev in revs) <= out.points.size
    for rev in revs:
        assert rev.points.dtype == POINT_DTYPE
        assert np.all(np.isfinite(rev.points['time']))
