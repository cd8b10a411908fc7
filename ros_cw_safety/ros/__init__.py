"""ROS 2 glue: message conversion, QoS, parameters, diagnostics. The only layer using rclpy."""
