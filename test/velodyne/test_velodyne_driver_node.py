"""The vlp16_driver node as a real process: UDP loopback, stale input, bad parameters."""

from __future__ import annotations

import socket
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from ros_cw_safety.contract import TOPIC_POINTS
from ros_cw_safety.points import POINT_DTYPE
from ros_cw_safety.ros.diagnostics import ERROR, status_level, values_dict
from ros_cw_safety.ros.pointcloud2 import from_msg
from ros_cw_safety.ros.qos import SENSOR_QOS
from ros_cw_safety.velodyne.revolution import RevolutionAssembler
from ros_cw_safety.velodyne.sources import KIND_DATA, read_pcap
from ros_harness import REPO, NodeProcess, wait_until
from sensor_msgs.msg import PointCloud2, PointField


def _free_udp_ports(n: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    for s in socks:
        s.bind(('127.0.0.1', 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def _expected_counts(pcap) -> list[int]:
    pkts = [p for p in read_pcap(pcap) if p.kind == KIND_DATA]
    asm = RevolutionAssembler()
    revs = asm.push([p.payload for p in pkts], [p.stamp_ns for p in pkts])
    revs.append(asm.flush())
    return [r.n_points for r in revs]


def _driver_status(diags):
    out = []
    for arr in list(diags):
        for st in arr.status:
            if st.name.endswith('vlp16_driver'):
                out.append(st)
    return out


def test_udp_loopback_publishes_revolutions_goes_error_when_stale_and_recovers(
        tmp_path, ros_env, probe, processes, shared_data) -> None:
    pcap = shared_data / 'vlp16_strongest.pcap'
    expected = _expected_counts(pcap)
    assert expected == [5599, 13980]
    port, pos_port = _free_udp_ports(2)
    clouds = probe.subscribe(TOPIC_POINTS, PointCloud2, SENSOR_QOS)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    node = NodeProcess.node('vlp16_driver', ros_env, tmp_path, parameters={
        'bind_address': '127.0.0.1', 'port': port, 'position_port': pos_port,
        'stale_timeout_s': 0.5})
    processes.append(node)
    wait_until(lambda: _driver_status(diags), 20.0, 'the driver on /diagnostics')
    wait_until(lambda: probe.node.count_publishers(TOPIC_POINTS) >= 1, 10.0, 'the publisher')
    # the node reports a missing sensor from the start
    assert status_level(_driver_status(diags)[-1]) == ERROR
    sender = subprocess.Popen(
        [sys.executable, str(REPO / 'test' / 'velodyne' / 'velodyne_udp_sender.py'), str(pcap),
         str(port), str(pos_port), '2', '2.0'], env=ros_env, stdout=subprocess.PIPE, text=True)
    try:
        # burst 1: the partial turn up to the cut, then (after 0.5 s of silence) the rest
        wait_until(lambda: len(clouds) >= 2, 15.0, 'two revolutions')
        counts = [from_msg(m).size for m in clouds[:2]]
        assert counts == expected
        msg = clouds[0]
        assert msg.header.frame_id == 'velodyne'
        # the XYZIRT layout with POINT_DTYPE's padding kept: 24-byte points on the wire
        assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
            ('x', 0, PointField.FLOAT32, 1), ('y', 4, PointField.FLOAT32, 1),
            ('z', 8, PointField.FLOAT32, 1), ('intensity', 12, PointField.FLOAT32, 1),
            ('ring', 16, PointField.UINT16, 1), ('return_type', 18, PointField.UINT8, 1),
            ('time', 20, PointField.FLOAT32, 1)]
        assert msg.point_step == POINT_DTYPE.itemsize == 24
        assert msg.row_step == 24 * msg.width and len(msg.data) == msg.row_step
        assert from_msg(msg).dtype == POINT_DTYPE
        n_before = len(_driver_status(diags))

        def stale_error():
            return any(status_level(s) == ERROR and 'no VLP-16 packets' in s.message
                       for s in _driver_status(diags)[n_before - 1:])

        wait_until(stale_error, 5.0, 'ERROR for the stale input')
        n_err = len(_driver_status(diags))
        wait_until(lambda: len(clouds) >= 4, 15.0, 'revolutions of the second burst')
        wait_until(lambda: any(status_level(s) < ERROR for s in _driver_status(diags)[n_err:]),
                   5.0, 'recovery without a restart')
        ok = [s for s in _driver_status(diags)[n_err:] if status_level(s) < ERROR][0]
        vals = values_dict(ok)
        assert int(vals['malformed_packets']) == 0
        assert int(vals['recv_buffer_bytes']) > 0
        assert int(vals['position_packets']) >= 16
        assert vals['clock_state'] in ('locked', 'suspect')
        assert node.alive()
    finally:
        sender.kill()
        sender.wait()


def test_pcap_input_publishes_the_recording_with_its_capture_stamps_then_reports_the_end(
        tmp_path, ros_env, probe, processes, shared_data) -> None:
    pcap = shared_data / 'vlp16_strongest.pcap'
    expected = _expected_counts(pcap)
    first_capture_ns = next(p.stamp_ns for p in read_pcap(pcap) if p.kind == KIND_DATA)
    clouds = probe.subscribe(TOPIC_POINTS, PointCloud2, SENSOR_QOS)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    # (best-effort clouds published before discovery would be lost: wait for the subscriber)
    processes.append(NodeProcess.node('vlp16_driver', ros_env, tmp_path, parameters={
        'input': 'pcap', 'pcap_path': str(pcap), 'pcap_rate': 0.2,
        'pcap_wait_for_subscriber_s': 20.0}))
    wait_until(lambda: len(clouds) >= 2, 25.0, 'the two revolutions of the pcap')
    assert [from_msg(m).size for m in clouds[:2]] == expected
    # stamped on the capture clock (the recording's time), not the replay's
    stamp0 = clouds[0].header.stamp.sec * 1_000_000_000 + clouds[0].header.stamp.nanosec
    assert abs(stamp0 - first_capture_ns) < 0.2e9
    wait_until(lambda: any('pcap finished' in s.message for s in _driver_status(diags)), 10.0,
               'the end of the pcap on /diagnostics')


def test_bad_parameter_exits_2_with_one_clear_line(tmp_path, ros_env) -> None:
    node = NodeProcess.node('vlp16_driver', ros_env, tmp_path,
                            parameters={'input': 'serial'})
    try:
        assert node.wait_exit(20.0) == 2
        lines = [ln for ln in node.output().splitlines() if 'ERROR' in ln]
        assert len(lines) == 1
        assert 'input' in lines[0] and 'udp, pcap' in lines[0]
    finally:
        node.stop()
