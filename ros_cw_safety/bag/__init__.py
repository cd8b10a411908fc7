"""rosbag2 replay and recording with ``rosbags`` (no ros2 CLI, no rosbag2_py)."""
