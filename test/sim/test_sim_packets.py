"""The emitted VLP-16 packets are byte-exact: two decoders rebuild the simulated cloud."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import velodyne_decoder as vd
from ros_cw_safety.sim import PacketCarry, Simulator, load_scenario, sensor_to_site
from ros_cw_safety.sim.outputs import BagSink, PcapSink, velodyne_typestore
from ros_cw_safety.sim.stream import StreamOptions, run_stream
from ros_cw_safety.velodyne import vlp16
from ros_cw_safety.velodyne.decoder import Vlp16Decoder
from ros_cw_safety.velodyne.encoder import encode_packets, us_past_hour
from scipy.spatial import cKDTree

T0_NS = 1_700_000_000_000_000_000


def _xyz(p):
    return np.stack([p['x'], p['y'], p['z']], axis=1).astype(np.float64)


def _packets(sim, n_revs):
    carry = PacketCarry()
    revs, pks, firsts = [], [], []
    for n in range(n_revs):
        rev = sim.revolution_index(n)
        pk, tf = sim.packets_for(rev, carry)
        revs.append(rev)
        pks.append(pk)
        firsts.append(tf)
    return revs, np.concatenate(pks), np.concatenate(firsts)


def test_the_packet_layout_is_byte_exact():
    az = np.arange(12, dtype=np.uint16).reshape(1, 12) * 40
    dist = np.full((1, 12, 32), 1234, np.uint16)
    refl = np.full((1, 12, 32), 77, np.uint8)
    pk = encode_packets(az, dist, refl, np.array([3_599_999_999], np.uint32), 0x39)[0]
    b = pk.tobytes()
    assert len(b) == 1206
    assert b[0:2] == b'\xff\xee' and b[100:102] == b'\xff\xee'
    assert int.from_bytes(b[102:104], 'little') == 40
    assert int.from_bytes(b[4:6], 'little') == 1234 and b[6] == 77
    assert int.from_bytes(b[1200:1204], 'little') == 3_599_999_999
    assert b[1204] == 0x39 and b[1205] == 0x22
    assert us_past_hour(3_600_000_000_000 + 1_500) == 1


def test_packets_decode_with_the_project_decoder_into_the_simulated_cloud():
    sim = Simulator(load_scenario('fixed_site'), t0_ns=T0_NS)
    revs, pk, t_first = _packets(sim, 3)
    assert pk.shape[1] == 1206
    # 754 packets/s: 75.35 per revolution at 600 rpm
    assert len(pk) == pytest.approx(3 * 0.1 / vlp16.PACKET_DURATION_SINGLE_S, abs=1.5)
    stamps = T0_NS + np.rint(t_first * 1e9).astype(np.int64)
    # the timestamp field is the host time of the first firing, us past the hour
    assert np.array_equal(pk[:, 1200:1204].copy().view('<u4')[:, 0], us_past_hour(stamps))
    out = Vlp16Decoder().decode(pk, stamps)
    assert out.n_malformed == 0
    rev = revs[1]
    tree = cKDTree(_xyz(out.points))
    dist, _ = tree.query(_xyz(rev.points))
    assert np.median(dist) < 0.005
    assert np.mean(dist < 0.01) > 0.99
    # and point times line up with the truth timeline
    i = np.argmin(np.abs(out.point_time_ns - rev.stamp_ns))
    assert abs(int(out.point_time_ns[i]) - rev.stamp_ns) < 100_000


def test_a_pcap_decodes_with_velodyne_decoder_to_ground_at_mounting_height_and_truth_objects(
        tmp_path):
    scn = load_scenario('fixed_site')
    sim = Simulator(scn, t0_ns=T0_NS)
    revs, pk, t_first = _packets(sim, 6)
    path = tmp_path / 's.pcap'
    sink = PcapSink(path)
    sink.write(pk, T0_NS + np.rint(t_first * 1e9).astype(np.int64))
    sink.close()
    clouds = list(vd.read_pcap(str(path), vd.Config(model=vd.Model.VLP16), as_pcl_structs=True))
    assert len(clouds) >= 5
    cloud = clouds[3].points
    xyz = _xyz(cloud)
    rho = np.hypot(xyz[:, 0], xyz[:, 1])
    # the site is flat: the near ground (rings 0-3) lies at -1.3 m in the sensor frame
    near = (cloud['ring'] <= 3) & (rho < 6.0)
    ground_z = np.median(xyz[near, 2])
    assert ground_z == pytest.approx(-scn.sensor.z, abs=0.03)
    # every worker seen this revolution: decoded points within 0.5 m of its truth centroid
    truth = revs[3].truth
    site = sensor_to_site(xyz, truth['sensor_pose'])
    tree = cKDTree(site[:, :2])
    seen = 0
    for o in truth['objects']:
        if o['class'] != 'worker' or o['n_points'] < 20:
            continue
        idx = tree.query_ball_point([o['x_m'], o['y_m']], 0.5)
        pts = site[idx]
        pts = pts[pts[:, 2] > 0.15]
        assert len(pts) >= 0.5 * o['n_points'], o['object_id']
        assert np.hypot(*(pts[:, :2].mean(0) - [o['x_m'], o['y_m']])) < 0.3
        assert pts[:, 2].max() == pytest.approx(o['size_z_m'], abs=0.25)
        seen += 1
    assert seen >= 2


def test_dual_return_packets_alternate_last_and_strongest_blocks():
    scn = load_scenario('crowded')
    scn = dataclasses.replace(scn, sensor=dataclasses.replace(scn.sensor, return_mode='dual'))
    sim = Simulator(scn, t0_ns=T0_NS)
    revs, pk, t_first = _packets(sim, 2)
    assert np.all(pk[:, 1204] == vlp16.RETURN_MODE_DUAL)
    assert len(pk) == pytest.approx(2 * 0.1 / vlp16.PACKET_DURATION_DUAL_S, abs=2)
    blocks = pk[:, :1200].reshape(-1, 6, 2, 100)
    az = blocks[..., 2:4].copy().view('<u2')[..., 0]
    assert np.array_equal(az[..., 0], az[..., 1])  # a pair shares the azimuth
    out = Vlp16Decoder().decode(pk, T0_NS + np.rint(t_first * 1e9).astype(np.int64))
    assert out.n_malformed == 0
    dist, _ = cKDTree(_xyz(out.points)).query(_xyz(revs[1].points))
    assert np.median(dist) < 0.005


def test_a_bag_holds_one_velodyne_scan_per_revolution(tmp_path):
    from rosbags.rosbag2 import Reader

    sim = Simulator(load_scenario('backhoe_swing'))
    stats = run_stream(sim, StreamOptions(duration_s=0.5, bag=str(tmp_path / 'bag'),
                                          truth=str(tmp_path / 't.jsonl'), t0_ns=T0_NS))
    assert stats.revolutions == 5
    ts = velodyne_typestore()
    with Reader(tmp_path / 'bag') as r:
        msgs = [ts.deserialize_cdr(raw, c.msgtype) for c, _, raw in r.messages()]
    assert len(msgs) == 5
    assert all(74 <= len(m.packets) <= 77 for m in msgs)
    first = msgs[0].packets[0]
    assert first.data.shape == (1206,)
    assert msgs[0].header.frame_id == 'velodyne'
    truth = [json.loads(x) for x in open(tmp_path / 't.jsonl')]
    assert truth[0]['event'] == 'sim_start' and truth[-1]['event'] == 'sim_end'
    assert BagSink is not None
