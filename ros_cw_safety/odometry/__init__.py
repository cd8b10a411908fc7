"""
LiDAR odometry (pure): KISS-ICP per revolution with deskew, health checks and reset.

    odo = LidarOdometry(OdometryConfig())
    result = odo.register(points, stamp_ns)   # OdometryResult: pose (odom <- velodyne), health
"""

from ros_cw_safety.odometry.config import OdometryConfig
from ros_cw_safety.odometry.odometry import (
    STATUS_DEGENERATE,
    STATUS_FAILED_HELD,
    STATUS_INSUFFICIENT,
    STATUS_MOUNT_MOVED,
    STATUS_OK,
    STATUS_RESET,
    STATUS_RESTARTED,
    LidarOdometry,
    OdometryResult,
    constraint_eigenvalues,
)

__all__ = [
    'STATUS_DEGENERATE', 'STATUS_FAILED_HELD', 'STATUS_INSUFFICIENT', 'STATUS_MOUNT_MOVED',
    'STATUS_OK', 'STATUS_RESET', 'STATUS_RESTARTED',
    'LidarOdometry', 'OdometryConfig', 'OdometryResult', 'constraint_eigenvalues',
]
