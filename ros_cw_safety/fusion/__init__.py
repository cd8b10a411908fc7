"""LiDAR track / iBeacon identity fusion (pure core, no rclpy)."""
