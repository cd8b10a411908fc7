"""Odometry poses are matched to candidates by stamp, not by arrival order."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_cw_safety.tracking import PoseBuffer, interpolate_pose
from ros_cw_safety.tracking.poses import (
    LOOKUP_EXACT,
    LOOKUP_INTERPOLATED,
    LOOKUP_MISSING,
    LOOKUP_PENDING,
)
from tracking_synthetic import stamp, yaw_pose


def _buffer(ks) -> PoseBuffer:
    buf = PoseBuffer(capacity=50, tolerance_ns=2_000_000, max_interpolation_s=0.25)
    for k in ks:
        buf.add(stamp(k), yaw_pose(0.1 * k, tx=k))
    return buf


def test_exact_stamp_within_tolerance_returns_that_pose() -> None:
    buf = _buffer(range(10))
    kind, pose = buf.lookup(stamp(4) + 1_000_000)
    assert kind == LOOKUP_EXACT
    assert pose[0, 3] == pytest.approx(4.0)


def test_a_dropped_odometry_message_is_interpolated() -> None:
    buf = _buffer([0, 1, 2, 4, 5])
    kind, pose = buf.lookup(stamp(3))
    assert kind == LOOKUP_INTERPOLATED
    assert pose[0, 3] == pytest.approx(3.0)
    assert math.atan2(pose[1, 0], pose[0, 0]) == pytest.approx(0.3)


def test_candidates_newer_than_every_pose_wait_and_too_old_or_gapped_are_missing() -> None:
    buf = _buffer([0, 1, 2, 9])
    assert buf.lookup(stamp(12))[0] == LOOKUP_PENDING
    assert buf.lookup(stamp(-3))[0] == LOOKUP_MISSING
    assert buf.lookup(stamp(5))[0] == LOOKUP_MISSING  # 0.7 s gap: no interpolation
    assert PoseBuffer().lookup(stamp(0))[0] == LOOKUP_PENDING


def test_a_pose_stamped_before_the_newest_restarts_the_buffer() -> None:
    buf = _buffer(range(5))
    assert buf.add(stamp(2), np.eye(4)) is False
    assert len(buf) == 1 and buf.newest_ns == stamp(2)


def test_interpolate_pose_ends_are_the_inputs() -> None:
    a, b = yaw_pose(0.2, 1.0, 2.0), yaw_pose(0.6, 3.0, -2.0)
    assert interpolate_pose(a, b, 0.0) == pytest.approx(a)
    assert interpolate_pose(a, b, 1.0) == pytest.approx(b)


def test_the_twist_comes_from_the_newest_pose_at_or_before_the_stamp() -> None:
    buf = PoseBuffer(capacity=50, tolerance_ns=2_000_000)
    for k in range(5):
        buf.add(stamp(k), yaw_pose(0.0), np.r_[float(k), np.zeros(5)])
    assert buf.twist_at(stamp(2) + 50_000_000)[0] == 2.0  # between revolutions 2 and 3
    assert buf.twist_at(stamp(3) - 1_000_000)[0] == 3.0  # within the tolerance of 3
    assert buf.twist_at(stamp(0) - 50_000_000)[0] == 0.0  # older than all: the oldest
    buf.add(stamp(5), yaw_pose(0.0), np.full(6, np.nan))  # a NaN twist is none
    assert buf.twist_at(stamp(5)) is None
    assert PoseBuffer().twist_at(stamp(0)) is None
