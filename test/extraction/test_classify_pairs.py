"""Two people passing each other close: one candidate wider than a person, still workers."""

from __future__ import annotations

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety.extraction.classify import classify, expected_person_points
from ros_cw_safety.extraction.config import ClassifyConfig, MachineConfig

SENSOR_M = 1.3


def _box(range_m: float, long_m: float, height_m: float, rings: int,
         bottom_m: float = 0.05) -> tuple[np.ndarray, dict]:
    """A candidate ``long_m`` across the line of sight, on ``rings`` rings, in the open."""
    c = np.zeros(1, dtype=contract.CANDIDATE_DTYPE)
    c['x'], c['range_m'], c['ground_z'] = range_m, range_m, -SENSOR_M
    c['min_x'], c['max_x'] = range_m - 0.2, range_m + 0.2
    c['min_y'], c['max_y'] = -long_m / 2, long_m / 2
    c['height_m'], c['volume_m3'] = height_m, 0.7
    c['n_points'] = int(2 * expected_person_points(np.array([range_m]), 0.2, SENSOR_M)[0])
    beyond = np.ones((1, 16), bool)  # nothing nearer; the lasers off it pass it
    extras = {'bottom_m': np.array([bottom_m]), 'width_m': np.array([long_m]),
              'rings': np.array([rings]), 'ring_width_m': np.array([long_m - 0.05]),
              'ring_width_hi_m': np.array([long_m - 0.05]), 'piece': np.zeros(1, bool),
              'hidden_rows': np.zeros((1, 16), bool), 'front_rows': np.zeros((1, 16), bool),
              'beyond_rows': beyond, 'clear_rows': beyond.copy()}
    return c, extras


def _cls(c: np.ndarray, extras: dict) -> int:
    classify(c, extras, ClassifyConfig(), MachineConfig(), 0.2, SENSOR_M)
    return int(c['object_class'][0])


def test_two_people_side_by_side_are_a_worker_candidate() -> None:
    # fixed_site revs 3-15: w2 walking past w1 at 4 m, one candidate 1.0-1.02 m long.
    assert _cls(*_box(4.0, 1.02, 1.65, 11)) == contract.CLASS_WORKER
    assert _cls(*_box(4.0, 1.15, 1.7, 11)) == contract.CLASS_WORKER


def test_as_wide_a_strip_of_a_trucks_side_or_the_arm_is_not() -> None:
    assert _cls(*_box(12.6, 1.1, 0.64, 1)) != contract.CLASS_WORKER  # low, one ring
    assert _cls(*_box(8.8, 1.1, 2.37, 6)) != contract.CLASS_WORKER  # taller than a person
    assert _cls(*_box(4.0, 1.3, 1.65, 11)) != contract.CLASS_WORKER  # wider than two
