"""Test node: on every cloud, publishes '<node clock now ns> <cloud stamp ns>' on clock_echo.

It subscribes to the clouds only once its echo publisher is matched, so a replay that waits for
subscribers cannot start before the test can hear the echoes.
"""

from __future__ import annotations

import rclpy
from rclpy.clock import Clock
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
        self._subscribed = False
        # A wall-clock timer: on sim time a timer would wait for the /clock the replay holds back.
        self._timer = self.create_timer(0.02, self._subscribe_once_heard,
                                        clock=Clock())

    def _subscribe_once_heard(self) -> None:
        if self._subscribed or self._pub.get_subscription_count() == 0:
            return
        self._subscribed = True
        self._timer.cancel()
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
