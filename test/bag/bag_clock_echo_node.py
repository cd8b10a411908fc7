"""Test node: on every cloud, publishes '<node clock now ns> <cloud stamp ns>' on clock_echo."""

from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from ros_cw_safety.ros.qos import RELIABLE_QOS
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String


class ClockEcho(Node):
    """Shows which time the node runs on (use_sim_time: the bag's /clock)."""

    def __init__(self) -> None:
        super().__init__('clock_echo')
        self._pub = self.create_publisher(String, 'clock_echo', RELIABLE_QOS)
        self.create_subscription(PointCloud2, 'velodyne_points', self._on_cloud, RELIABLE_QOS)

    def _on_cloud(self, msg: PointCloud2) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._pub.publish(String(data=f'{self.get_clock().now().nanoseconds} {stamp}'))


def main() -> None:
    rclpy.init()
    node = ClockEcho()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
