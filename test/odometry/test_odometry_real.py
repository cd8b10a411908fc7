"""Odometry on the real VLP-16 recordings (../shared/data): a still sensor stays still."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from ros_cw_safety.odometry import STATUS_OK, LidarOdometry, OdometryConfig
from ros_cw_safety.velodyne import bag_input
from ros_cw_safety.velodyne.revolution import RevolutionAssembler, RevolutionConfig
from scipy.spatial.transform import Rotation


def _bag_revolutions(shared_data: Path) -> list[np.ndarray]:
    asm = RevolutionAssembler(RevolutionConfig())
    revs = []
    for data, stamp in bag_input.iter_packets(shared_data / 'vlp16_dual_nebula'):
        revs += asm.push(data, stamp)
    tail = asm.flush()
    return [r.points for r in revs + ([tail] if tail is not None else []) if r.complete]


def test_the_still_indoor_recording_gives_a_still_trajectory(shared_data: Path) -> None:
    revs = _bag_revolutions(shared_data)
    assert len(revs) >= 3
    odo = LidarOdometry(OdometryConfig(max_num_threads=1))
    # The recording's revolutions over and over (3 s): real noise, a sensor that does not move.
    results = [odo.register(revs[k % len(revs)], 1_700_000_000_000_000_000 + k * 100_000_000)
               for k in range(30)]
    assert all(r.status == STATUS_OK for r in results)
    for r in results:
        assert np.linalg.norm(r.pose[:3, 3]) < 0.05
        assert math.degrees(Rotation.from_matrix(r.pose[:3, :3]).magnitude()) < 0.5
        assert np.linalg.norm(r.linear_velocity) < 0.5  # m/s
