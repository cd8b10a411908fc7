"""nav_msgs/Odometry -> 4x4 pose (one conversion for every node)."""

from __future__ import annotations

import numpy as np
from nav_msgs.msg import Odometry
from scipy.spatial.transform import Rotation


def odom_pose(msg: Odometry) -> np.ndarray | None:
    """
    4x4 pose odom <- velodyne of an Odometry message (quaternion normalised).

    None for a pose that is not one (NaN/inf values, a zero quaternion): callers count and
    drop such messages instead of tracking with a garbage pose.
    """
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    vals = np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w], dtype=float)
    if not np.all(np.isfinite(vals)) or np.linalg.norm(vals[3:]) < 1e-9:
        return None
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat(vals[3:]).as_matrix()
    pose[:3, 3] = vals[:3]
    return pose
