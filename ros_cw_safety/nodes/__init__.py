"""One thin rclpy node per executable (ros2 run ros_cw_safety <node>)."""
