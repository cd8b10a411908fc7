"""
The one point layout of the project (pure numpy).

``POINT_DTYPE`` is the velodyne_pointcloud XYZIRT layout that downstream tools expect, plus a
return type, with explicit offsets (padding is part of the layout, never assumed away):

=========== ======= ====== =====================================================
field       dtype   offset meaning
=========== ======= ====== =====================================================
x, y, z     float32 0,4,8  metres, sensor frame ``velodyne`` (REP 103: x fwd, z up)
intensity   float32 12     calibrated reflectivity, 0..255
ring        uint16  16     laser ring by elevation order, 0 = lowest (-15 deg)
return_type uint8   18     RETURN_* constant below
time        float32 20     seconds relative to the cloud's header stamp
=========== ======= ====== =====================================================
"""

from __future__ import annotations

import numpy as np

POINT_DTYPE = np.dtype(
    {
        'names': ['x', 'y', 'z', 'intensity', 'ring', 'return_type', 'time'],
        'formats': ['<f4', '<f4', '<f4', '<f4', '<u2', 'u1', '<f4'],
        'offsets': [0, 4, 8, 12, 16, 18, 20],
        'itemsize': 24,
    }
)

# return_type values (the VLP-16 manual's return modes; in dual mode each block pair holds the
# last return and the strongest, or the second strongest when both are the same).
RETURN_STRONGEST = 1
RETURN_LAST = 2
RETURN_SECOND_STRONGEST = 3

# Labels of the extraction's labelled cloud (field ``label``).
LABEL_UNKNOWN = 0
LABEL_GROUND = 1
LABEL_OBJECT = 2
LABEL_WORKER = 3
LABEL_BUCKET = 4
LABEL_VEHICLE = 5
LABEL_STATIC = 6
LABEL_NOISE = 7


def empty_points(n: int = 0) -> np.ndarray:
    """Zero-filled structured array of ``n`` points in :data:`POINT_DTYPE`."""
    return np.zeros(n, dtype=POINT_DTYPE)


def xyz(points: np.ndarray) -> np.ndarray:
    """(N, 3) float64 copy of the coordinates of a structured point array."""
    return np.stack([points['x'], points['y'], points['z']], axis=1).astype(np.float64)
