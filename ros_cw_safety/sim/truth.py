"""
Ground truth of the simulator: one JSON record per revolution, plus event records.

The file (``--truth FILE``) is JSON lines. Every line is either a **revolution record** or an
**event record** (has the key ``"event"``). All stamps are host-clock nanoseconds of the simulated
instant (real-time mode: ``t0_ns`` = ``time.time_ns()`` when streaming starts, so they share the
timeline of the packets' µs-past-the-hour and of the nodes' stamps; ``--fast`` and the Python API
use the same mapping from a given ``t0_ns``).

Revolution record (state at the revolution's first firing)::

    {"stamp_ns": int,              # host ns of the revolution's first firing (sensor azimuth 0)
     "revolution": int,            # index since the start
     "lidar_active": bool,         # false while the scenario's LiDAR dropout silences the sensor
     "sensor_pose": {"x", "y", "z", "yaw", "pitch", "roll"},   # site frame, m / rad
     "machine": null | {
         "x", "y",                 # swing centre on the ground, site frame
         "yaw_undercarriage", "swing_yaw",   # rad; upper-structure heading = sum of both
         "operating": bool,        # digging or travelling (false when idle)
         "bucket": {"x", "y", "z"},          # bucket centroid
         "motion_area_radius_m": float,      # semi-outdoor space: circle around swing_center
         "swing_center": {"x", "y"}},
     "objects": [{
         "object_id": str,         # stable: worker path id, 'machine', 'bucket', static ids
         "class": str,             # worker | bucket | machine | truck | cone | post | chair |
                                   # box | door (elevator door, a modifier)
         "x_m", "y_m", "z_m",      # centroid, site frame
         "yaw_rad",
         "size_x_m", "size_y_m", "size_z_m",   # body box (z = height of the body)
         "posture": str,           # standing | walking | crouching | sitting | '' (not a person)
         "moving": bool,
         "zone": str,              # outdoor | semi_outdoor (inside the machine's motion area) |
                                   # semi_underground (pit) | underground
         "in_motion_area": bool,
         "beacon": str,            # '<uuid>/<major>/<minor>' or '' (untagged, or not a worker)
         "worker_id": str,         # registry id or ''
         "visible": bool,          # at least sensor.min_points_visible returns this revolution
         "n_points": int}]}        # strongest returns on the object this revolution

Event records (instant events when they happen; activities with a duration — near the
machine, sitting, waiting — once they end, with ``start_ns`` and ``end_ns``)::

    {"event": "sim_start", "stamp_ns", "t0_ns", "scenario", "seed", "rpm", "return_mode",
     "revolution_s", "workers": [{"object_id", "worker_id", "beacon", "beacons"}]}
        beacon: the worker's primary tag (the id the fusion reports him under); beacons:
        every tag he carries, the primary first (older truth files: beacon only)
    {"event": "lidar_dropout", "start_ns", "end_ns"}
    {"event": "motion_area_entry", "object_id", "worker_id", "stamp_ns"}   # worker crosses in
    {"event": "motion_area_exit", "object_id", "worker_id", "stamp_ns"}
    {"event": "activity", "kind", "agent_id", "subject", "state", "start_ns", "end_ns"}
        kinds (contract.ACTIVITY_*, the geofence's names): alerted_near_construction_vehicle
        (worker inside the motion area while the machine operates; subject 'machine'),
        getting_on_off_elevator (entering / leaving a car; subject: elevator id, state on |
        off), door (agent_id: '<elevator>_door', state opened | closed), sitting,
        waiting_for_elevator (standing still >= 2 s in front of an elevator door; subject:
        elevator id). Older truth files: near_machine, elevator_get_on / _off, waiting.
    {"event": "sim_end", "stamp_ns", "revolutions"}

Events are derived from the truth sampled once per revolution (10 Hz at 600 rpm), so their
stamps are revolution stamps.
"""

from __future__ import annotations

import json
import math
from typing import IO, Any

import numpy as np

TRUTH_CLASSES = ('worker', 'bucket', 'machine', 'truck', 'cone', 'post', 'chair', 'box', 'door')


def _r(v: float, nd: int = 4) -> float:
    return round(float(v), nd)


def object_record(body, zone: str, in_area: bool, beacon: str, n_points: int,
                  min_points: int) -> dict[str, Any]:
    """One entry of a revolution record's ``objects``."""
    posture = body.posture if body.cls == 'worker' else ''
    return {
        'object_id': body.object_id, 'class': body.cls,
        'x_m': _r(body.centre[0]), 'y_m': _r(body.centre[1]), 'z_m': _r(body.centre[2]),
        'yaw_rad': _r(math.remainder(body.yaw, 2 * math.pi)),
        'size_x_m': _r(body.size[0], 3), 'size_y_m': _r(body.size[1], 3),
        'size_z_m': _r(body.size[2], 3),
        'posture': posture, 'moving': bool(body.moving), 'zone': zone,
        'in_motion_area': bool(in_area), 'beacon': beacon, 'worker_id': body.worker_id,
        'visible': bool(n_points >= min_points), 'n_points': int(n_points),
    }


def machine_record(m) -> dict[str, Any] | None:
    """The ``machine`` entry of a revolution record (None without a machine)."""
    if m is None:
        return None
    return {'x': _r(m.x), 'y': _r(m.y), 'yaw_undercarriage': _r(m.yaw_undercarriage),
            'swing_yaw': _r(math.remainder(m.swing_yaw, 2 * math.pi)),
            'operating': bool(m.operating),
            'bucket': {'x': _r(m.bucket[0]), 'y': _r(m.bucket[1]), 'z': _r(m.bucket[2])},
            'motion_area_radius_m': _r(m.motion_area_radius_m, 3),
            'swing_center': {'x': _r(m.x), 'y': _r(m.y)}}


def sensor_pose_record(pose: np.ndarray) -> dict[str, float]:
    """The ``sensor_pose`` entry (the sensor is mounted level: pitch = roll = 0)."""
    return {'x': _r(pose[0]), 'y': _r(pose[1]), 'z': _r(pose[2]),
            'yaw': _r(math.remainder(float(pose[3]), 2 * math.pi)), 'pitch': 0.0, 'roll': 0.0}


class TruthWriter:
    """JSON-lines writer of revolution and event records."""

    def __init__(self, stream: IO[str]) -> None:
        self.stream = stream

    def write(self, record: dict[str, Any]) -> None:
        """Append one record as a line."""
        self.stream.write(json.dumps(record, separators=(',', ':')) + '\n')

    def flush(self) -> None:
        """Flush the stream."""
        self.stream.flush()


def read_truth(path) -> tuple[list[dict], list[dict]]:
    """(revolution records, event records) of a truth file."""
    revs, events = [], []
    with open(path, encoding='utf-8') as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            rec = json.loads(line)
            (events if 'event' in rec else revs).append(rec)
    return revs, events
