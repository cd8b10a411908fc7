"""
Odometry poses buffered by stamp, so candidates are matched to the pose of their revolution.

Candidates and odometry travel on separate topics and arrive in either order; the tracker looks
the pose up by the candidates' stamp: an exact match (within a tolerance), else an
interpolation between the two bracketing poses (a dropped odometry message), else nothing yet.
The odometry's twist is buffered with its pose (one stamp lookup for both).
"""

from __future__ import annotations

import bisect
from collections import deque

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

LOOKUP_EXACT = 'exact'
LOOKUP_INTERPOLATED = 'interpolated'
LOOKUP_PENDING = 'pending'  # newer than every buffered pose: wait for odometry
LOOKUP_MISSING = 'missing'  # older than the buffer, or a gap too long to interpolate


def interpolate_pose(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    """Pose between 4x4 ``a`` (w = 0) and ``b`` (w = 1): slerp rotation, linear translation."""
    rots = Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]]))
    out = np.eye(4)
    out[:3, :3] = Slerp([0.0, 1.0], rots)([w]).as_matrix()[0]
    out[:3, 3] = (1.0 - w) * a[:3, 3] + w * b[:3, 3]
    return out


class PoseBuffer:
    """The last ``capacity`` odometry poses (odom <- sensor) and twists, sorted by stamp."""

    def __init__(self, capacity: int = 100, tolerance_ns: int = 2_000_000,
                 max_interpolation_s: float = 0.5) -> None:
        self._stamps: deque[int] = deque(maxlen=capacity)
        self._poses: deque[np.ndarray] = deque(maxlen=capacity)
        self._twists: deque[np.ndarray | None] = deque(maxlen=capacity)
        self.tolerance_ns = int(tolerance_ns)
        self.max_interpolation_ns = int(max_interpolation_s * 1e9)

    def __len__(self) -> int:
        return len(self._stamps)

    @property
    def newest_ns(self) -> int | None:
        """Stamp of the newest pose."""
        return self._stamps[-1] if self._stamps else None

    def newest(self) -> np.ndarray | None:
        """The newest pose."""
        return self._poses[-1] if self._poses else None

    def clear(self) -> None:
        """Forget every pose (odometry restarted)."""
        self._stamps.clear()
        self._poses.clear()
        self._twists.clear()

    def add(self, stamp_ns: int, pose: np.ndarray, twist: np.ndarray | None = None) -> bool:
        """
        Buffer one pose (and its (6,) sensor-frame twist [v, w]); False when time went back.

        The buffer is cleared first then: a pose at or before the newest stamp means the
        odometry or a replay restarted, the old poses belong to another run.
        """
        restarted = bool(self._stamps) and stamp_ns <= self._stamps[-1]
        if restarted:
            self.clear()
        self._stamps.append(int(stamp_ns))
        self._poses.append(np.asarray(pose, dtype=float).copy())
        tw = None if twist is None else np.asarray(twist, dtype=float).reshape(6).copy()
        self._twists.append(tw if tw is not None and np.isfinite(tw).all() else None)
        return not restarted

    def twist_at(self, stamp_ns: int) -> np.ndarray | None:
        """
        The twist of the newest pose at (within the tolerance) or before ``stamp_ns``.

        Older than every pose: the oldest one's (constant velocity); None when it has none.
        """
        if not self._stamps:
            return None
        k = bisect.bisect_right(self._stamps, stamp_ns + self.tolerance_ns)
        return self._twists[max(k - 1, 0)]

    def lookup(self, stamp_ns: int) -> tuple[str, np.ndarray | None]:
        """The pose at ``stamp_ns`` and how it was found (a LOOKUP_* constant)."""
        if not self._stamps:
            return LOOKUP_PENDING, None
        stamps = self._stamps
        k = bisect.bisect_left(stamps, stamp_ns)
        for j in (k - 1, k):
            if 0 <= j < len(stamps) and abs(stamps[j] - stamp_ns) <= self.tolerance_ns:
                return LOOKUP_EXACT, self._poses[j]
        if k >= len(stamps):
            return LOOKUP_PENDING, None
        if k == 0:
            return LOOKUP_MISSING, None
        t0, t1 = stamps[k - 1], stamps[k]
        if t1 - t0 > self.max_interpolation_ns:
            return LOOKUP_MISSING, None
        w = (stamp_ns - t0) / (t1 - t0)
        return LOOKUP_INTERPOLATED, interpolate_pose(self._poses[k - 1], self._poses[k], w)
