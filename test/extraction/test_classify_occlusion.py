"""Classification of a person seen in part through a gap in something nearer."""

from __future__ import annotations

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety.extraction.classify import _ELEVATIONS_RAD, classify
from ros_cw_safety.extraction.config import ClassifyConfig, MachineConfig

SENSOR_M = 1.3  # fixed_site's mount


def _one_ring(range_m: float, ring: int, others: str) -> tuple[np.ndarray, dict]:
    """
    A 0.35 m wide segment of one ring at ``range_m`` (8 points: a person's hips or chest).

    ``others``: what the other lasers between the ground and a person's shoulders meet in its
    columns: 'front' (something nearer, e.g. the arm's pieces) or 'beyond' (they pass it).
    """
    z = SENSOR_M + range_m * np.tan(_ELEVATIONS_RAD[ring])
    c = np.zeros(1, dtype=contract.CANDIDATE_DTYPE)
    c['x'], c['range_m'], c['ground_z'] = range_m, range_m, -SENSOR_M
    c['min_x'], c['max_x'] = range_m - 0.1, range_m + 0.1
    c['min_y'], c['max_y'] = -0.17, 0.17
    c['height_m'], c['n_points'], c['volume_m3'] = z + 0.01, 8, 0.05
    beam = SENSOR_M + range_m * np.tan(_ELEVATIONS_RAD)
    body = (beam >= 0.0) & (beam <= 1.45)
    body[ring] = False
    front = (body if others == 'front' else np.zeros(16, bool))[None, :]
    beyond = ~front
    beyond[0, ring] = False
    extras = {'bottom_m': np.array([z - 0.01]), 'width_m': np.array([0.35]),
              'rings': np.array([1]), 'ring_width_m': np.array([0.35]),
              'ring_width_hi_m': np.array([0.35]), 'piece': np.zeros(1, bool),
              'hidden_rows': np.zeros((1, 16), bool), 'front_rows': front,
              'beyond_rows': beyond, 'clear_rows': beyond.copy()}
    return c, extras


def _cls(c: np.ndarray, extras: dict) -> int:
    classify(c, extras, ClassifyConfig(), MachineConfig(), 0.2, SENSOR_M)
    return int(c['object_class'][0])


def test_one_ring_of_a_person_between_nearer_pieces_is_a_worker() -> None:
    # fixed_site rev 305: w4 at 11.6 m behind the arm, only the laser at 0.69 m reaches him.
    assert _cls(*_one_ring(11.6, 6, 'front')) == contract.CLASS_WORKER
    # His chest alone (1.10 m), his legs and hips hidden.
    assert _cls(*_one_ring(11.6, 7, 'front')) == contract.CLASS_WORKER


def test_one_ring_segment_in_the_open_is_no_worker() -> None:
    # The same segment where the lasers above and below it pass it: a rope, an edge.
    assert _cls(*_one_ring(11.6, 6, 'beyond')) != contract.CLASS_WORKER
    assert _cls(*_one_ring(11.6, 7, 'beyond')) != contract.CLASS_WORKER
