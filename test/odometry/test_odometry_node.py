"""The odometry node over DDS: one nav_msgs/Odometry per revolution, stamped with it."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from odometry_synthetic import REVOLUTION_S, SyntheticSite, drive_pose
from ros_cw_safety.contract import TOPIC_ODOM, TOPIC_POINTS
from ros_cw_safety.ros.diagnostics import values_dict
from ros_cw_safety.ros.pointcloud2 import to_msg
from ros_cw_safety.ros.qos import SENSOR_QOS
from ros_harness import NodeProcess, wait_until
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

T0_NS = 1_700_000_000_000_000_000


def test_odometry_node_publishes_the_pose_of_each_revolution_with_health(
        tmp_path, ros_env, probe, processes) -> None:
    odom = probe.subscribe(TOPIC_ODOM, Odometry)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    processes.append(NodeProcess.node('odometry', ros_env, tmp_path,
                                      parameters={'odometry.max_num_threads': 1}))
    pub = probe.publisher(TOPIC_POINTS, PointCloud2, SENSOR_QOS)
    probe.wait_for_subscribers(pub, timeout_s=15.0)
    site = SyntheticSite(drive_pose(2.0))
    sent = []
    for k in range(12):
        stamp = T0_NS + k * 100_000_000
        h = Header(frame_id='velodyne')
        h.stamp.sec, h.stamp.nanosec = divmod(stamp, 1_000_000_000)
        pub.publish(to_msg(site.revolution(k * REVOLUTION_S), h))
        sent.append(stamp)
        # One at a time: the node keeps only the newest revolution while busy.
        wait_until(lambda h=h: odom and odom[-1].header.stamp == h.stamp, 10.0,
                   f'odometry {k}')
    got = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in odom]
    assert got[-1] == sent[-1] and set(got) <= set(sent)
    last = odom[-1]
    assert (last.header.frame_id, last.child_frame_id) == ('odom', 'velodyne')
    assert 1.0 < last.pose.pose.position.x < 2.0 * 11 * REVOLUTION_S + 0.3
    assert last.pose.covariance[0] > 0.0 and last.twist.twist.linear.x > 1.0

    def health():
        for arr in list(diags):
            for st in arr.status:
                if st.name == 'odometry' and 'registration_ms' in values_dict(st):
                    return values_dict(st)
        return None

    v = wait_until(health, 5.0, 'odometry health with registration time')
    assert int(v['points_used']) > 100 and v['degenerate'] in ('true', 'false')
