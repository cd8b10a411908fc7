"""
Worker tracker (pure): constant-velocity Kalman tracks in odom, gated Hungarian association.

Offline use (the eval drives it like this)::

    tracker = Tracker(TrackerConfig())
    for candidates, pose, stamp_ns in revolutions:
        tracks = tracker.update(candidates, stamp_ns, pose)   # list[Track], odom frame
"""

from ros_cw_safety.tracking.config import (
    ASSOCIATION_HUNGARIAN,
    ASSOCIATION_NEAREST,
    TrackerConfig,
)
from ros_cw_safety.tracking.poses import PoseBuffer, interpolate_pose
from ros_cw_safety.tracking.tracker import (
    LateCandidatesError,
    Track,
    Tracker,
    TrackerCounters,
    candidates_to_odom,
)

__all__ = [
    'ASSOCIATION_HUNGARIAN', 'ASSOCIATION_NEAREST', 'LateCandidatesError', 'PoseBuffer', 'Track',
    'Tracker', 'TrackerConfig', 'TrackerCounters', 'candidates_to_odom', 'interpolate_pose',
]
