"""VLP-16 protocol: constants, packet decoder, revolution assembly, sources (pure: no rclpy)."""
