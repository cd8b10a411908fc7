"""The extraction node over DDS: a real revolution in, candidates and the labelled cloud out."""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from extraction_real import pcap_revolutions
from ros_cw_safety import contract, points
from ros_cw_safety.ros.diagnostics import values_dict
from ros_cw_safety.ros.pointcloud2 import from_msg, to_msg
from ros_cw_safety.ros.qos import RELIABLE_QOS, SENSOR_QOS
from ros_harness import NodeProcess, wait_until
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray


def _stamp(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def test_extraction_node_publishes_candidates_and_labels_for_a_real_revolution(
        tmp_path, ros_env, probe, processes, shared_data) -> None:
    pts, stamp_ns = pcap_revolutions(shared_data)[0]
    cands = probe.subscribe(contract.TOPIC_CANDIDATES, PointCloud2, RELIABLE_QOS)
    labelled = probe.subscribe(contract.TOPIC_LABELLED, PointCloud2, SENSOR_QOS)
    markers = probe.subscribe(contract.TOPIC_CANDIDATE_MARKERS, MarkerArray, RELIABLE_QOS)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    proc = NodeProcess.node('extraction', ros_env, tmp_path,
                            parameters={'ground.sensor_height_m': 1.7})
    processes.append(proc)
    pub = probe.publisher(contract.TOPIC_POINTS, PointCloud2, SENSOR_QOS)
    probe.wait_for_subscribers(pub, 1, timeout_s=20.0)
    header = Header(stamp=_stamp(stamp_ns), frame_id=contract.FRAME_SENSOR)
    msg = to_msg(pts, header)

    def got_all() -> bool:
        if not (cands and labelled and markers):
            pub.publish(msg)  # best-effort input: resend until the node has answered
            return False
        return True

    wait_until(got_all, 20.0, 'candidates, labelled cloud and markers from the node')
    table = from_msg(cands[0])
    assert table.dtype.names == contract.CANDIDATE_DTYPE.names
    assert cands[0].header.frame_id == contract.FRAME_SENSOR
    assert (cands[0].header.stamp.sec, cands[0].header.stamp.nanosec) == \
        (header.stamp.sec, header.stamp.nanosec)
    assert table.size >= 3
    lab = from_msg(labelled[0])
    assert lab.shape[0] == pts.shape[0]
    assert np.allclose(lab['x'], pts['x'], equal_nan=True)
    assert np.mean(lab['label'] == points.LABEL_GROUND) > 0.3
    clustered = lab['cluster_id'] >= 0
    assert set(np.unique(lab['cluster_id'][clustered])) <= set(table['id'].tolist())
    arr = markers[0]
    assert arr.markers[0].action == Marker.DELETEALL
    assert len(arr.markers) == table.size + 1
    assert {m.ns for m in arr.markers[1:]} <= set(contract.CLASS_NAMES.values())

    def timings_reported() -> dict | None:
        for d in list(diags):
            for st in d.status:
                if st.name.endswith('extraction'):
                    v = values_dict(st)
                    if int(v.get('revolutions', '0')) >= 1:
                        return v
        return None

    v = wait_until(timings_reported, 10.0, 'per-stage timings on /diagnostics')
    for stage in ('range_image', 'ground', 'clustering', 'classify', 'total'):
        assert float(v[f'{stage}_ms']) > 0.0


def test_extraction_node_refuses_an_invalid_parameter_with_one_line(
        tmp_path, ros_env, processes) -> None:
    proc = NodeProcess.node('extraction', ros_env, tmp_path,
                            parameters={'machine.reach_min_m': 12.0})
    processes.append(proc)
    assert proc.wait_exit(20.0) == 2
    assert 'reach_max_m' in proc.output()
