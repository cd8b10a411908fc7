"""The pit (semi-underground) from ground below the site level, on simulated terrain."""

from __future__ import annotations

import numpy as np
from ros_cw_safety.zones.config import PitConfig
from ros_cw_safety.zones.pit import PitDetector
from shapely.geometry import Point, box

SENSOR_Z = 0.0  # odom origin at the sensor, 2 m above the ground
GROUND_Z = -2.0
PIT = box(6.0, 2.0, 9.0, 4.0)  # 3 m x 2 m, 1.5 m deep


def _terrain_cloud(rng, pit_depth: float = 1.5, n: int = 30000) -> tuple[np.ndarray, np.ndarray]:
    """Points on a flat site with a pit; only the pit's far part is visible from the sensor."""
    r = np.sqrt(rng.uniform(1.0, 20.0 ** 2, n))
    a = rng.uniform(-np.pi, np.pi, n)
    x, y = r * np.cos(a), r * np.sin(a)
    z = GROUND_Z + rng.normal(0.0, 0.02, n)
    in_pit = (x > 6.0) & (x < 9.0) & (y > 2.0) & (y < 4.0)
    z[in_pit] -= pit_depth
    ground = ~in_pit  # the extraction's plane fit labels only the site level as ground
    # The near wall shadows the first half of the floor (seen from the origin).
    hidden = in_pit & (x < 7.5)
    keep = ~hidden
    return np.stack([x, y, z], axis=1)[keep], ground[keep]


def test_pit_is_found_where_the_ground_lies_below_the_site_level() -> None:
    rng = np.random.default_rng(1)
    det = PitDetector(PitConfig(min_hits=3))
    changed = [det.update(*_terrain_cloud(rng)) for _ in range(5)]
    assert changed[:2] == [False, False] and any(changed[2:])
    assert len(det.zones) == 1
    pit = det.zones[0]
    assert pit.category == 'semi_underground' and pit.source == 'pit'
    assert abs(det.site_level_m - GROUND_Z) < 0.05
    assert pit.polygon.contains(Point(8.2, 3.0))
    visible = box(7.5, 2.0, 9.0, 4.0)
    # The fence covers the visible floor and stays within a cell of the real pit.
    assert pit.polygon.intersection(visible).area > 0.8 * visible.area
    assert pit.polygon.difference(PIT.buffer(0.75)).area < 0.5


def test_no_pit_on_flat_ground_and_a_filled_pit_disappears() -> None:
    rng = np.random.default_rng(2)
    flat = PitDetector(PitConfig())
    for _ in range(6):
        flat.update(*_terrain_cloud(rng, pit_depth=0.0), )
    assert flat.zones == ()
    det = PitDetector(PitConfig(min_hits=3))
    for _ in range(5):
        det.update(*_terrain_cloud(rng))
    assert det.zones
    for _ in range(40):
        det.update(*_terrain_cloud(rng, pit_depth=0.0))
    assert det.zones == ()


def test_level_is_estimated_without_ground_labels_and_reflections_are_ignored() -> None:
    rng = np.random.default_rng(3)
    det = PitDetector(PitConfig(min_hits=2))
    for _ in range(4):
        xyz, _ = _terrain_cloud(rng)
        ghosts = np.column_stack([rng.uniform(-15, -10, 50), rng.uniform(-2, 2, 50),
                                  np.full(50, GROUND_Z - 20.0)])  # multipath below the site
        det.update(np.vstack([xyz, ghosts]), None)
    assert abs(det.site_level_m - GROUND_Z) < 0.1
    assert [z.name for z in det.zones] == ['pit_1']
    assert det.zones[0].polygon.contains(Point(8.2, 3.0))
