"""
The topic contract in code (pure: no rclpy). docs/topics.md is its prose; keep both in step.

Topic names are relative so namespaces and remaps work. Structured data travels in standard
messages only:

- numeric per-object tables (extraction candidates) as a PointCloud2 with one "point" per
  object, dtype :data:`CANDIDATE_DTYPE` (typed, zero-copy);
- per-object state with strings (tracks, identities, alerts, sightings, activities) as
  diagnostic_msgs/DiagnosticArray, one DiagnosticStatus per object whose KeyValue keys are the
  ``*_KEYS`` tuples below. Units are in the key names (``_m``, ``_mps``, ``_s``, ``_ns``,
  ``_dbm``); frames are given per topic.
"""

from __future__ import annotations

import numpy as np

# --- frames (REP 105) --------------------------------------------------------------------
FRAME_ODOM = 'odom'
FRAME_BASE = 'base_link'
FRAME_SENSOR = 'velodyne'

# --- topics ------------------------------------------------------------------------------
TOPIC_POINTS = 'velodyne_points'  # sensor_msgs/PointCloud2, POINT_DTYPE, frame velodyne
TOPIC_LABELLED = 'extraction/labelled_points'  # PointCloud2, LABELLED_POINT fields
TOPIC_CANDIDATES = 'extraction/candidates'  # PointCloud2 table of CANDIDATE_DTYPE
TOPIC_CANDIDATE_MARKERS = 'extraction/markers'  # visualization_msgs/MarkerArray
TOPIC_ODOM = 'odom'  # nav_msgs/Odometry, odom -> velodyne
TOPIC_TRACKS = 'tracks'  # DiagnosticArray, TRACK_KEYS, positions in odom
TOPIC_TRACK_MARKERS = 'tracks/markers'  # MarkerArray
TOPIC_SIGHTINGS = 'ble/sightings'  # DiagnosticArray, SIGHTING_KEYS
TOPIC_IDENTIFIED = 'identified_tracks'  # DiagnosticArray, TRACK_KEYS + IDENTITY_KEYS
TOPIC_IDENTITY_MARKERS = 'identity/markers'  # MarkerArray
TOPIC_ALERTS = 'alerts'  # DiagnosticArray, OVERALL_KEYS + AGENT_KEYS
TOPIC_ACTIVITIES = 'activities'  # DiagnosticArray, ACTIVITY_KEYS
TOPIC_ACTIVITY_MARKERS = 'activities/markers'  # MarkerArray (activity annotations as text)
TOPIC_ZONES = 'zones'  # DiagnosticArray (latched), ZONE_KEYS
TOPIC_ZONE_MARKERS = 'zones/markers'  # MarkerArray (latched)
TOPIC_SIM_TRUTH = 'sim/truth'  # DiagnosticArray, TRUTH_KEYS (simulator only)

# --- extraction candidates (PointCloud2 table, frame velodyne) -----------------------------
CLASS_UNKNOWN = 0
CLASS_WORKER = 1
CLASS_BUCKET = 2
CLASS_VEHICLE = 3
CLASS_STATIC = 4  # cones, posts, machine parts: objects that do not move
CLASS_OTHER = 5
CLASS_NAMES = {
    CLASS_UNKNOWN: 'unknown',
    CLASS_WORKER: 'worker',
    CLASS_BUCKET: 'bucket',
    CLASS_VEHICLE: 'vehicle',
    CLASS_STATIC: 'static',
    CLASS_OTHER: 'other',
}
CLASS_IDS = {v: k for k, v in CLASS_NAMES.items()}

CANDIDATE_DTYPE = np.dtype(
    {
        'names': [
            'id', 'object_class', 'moving',
            'x', 'y', 'z',  # centroid, m, sensor frame
            'min_x', 'min_y', 'min_z', 'max_x', 'max_y', 'max_z',  # axis-aligned box, m
            'height_m',  # top of the object above local ground
            'ground_z',  # local ground height under the object, m, sensor frame
            'range_m',  # horizontal distance from the sensor
            'volume_m3',  # occupied-voxel volume
            'n_points',
        ],
        'formats': [
            '<u4', 'u1', 'u1',
            '<f4', '<f4', '<f4',
            '<f4', '<f4', '<f4', '<f4', '<f4', '<f4',
            '<f4', '<f4', '<f4', '<f4',
            '<u4',
        ],
        'offsets': [0, 4, 5, 8, 12, 16, 20, 24, 28, 32, 36, 40, 44, 48, 52, 56, 60],
        'itemsize': 64,
    }
)

# --- extraction labelled cloud (PointCloud2, frame velodyne) -------------------------------
# POINT_DTYPE's fields at the same offsets, plus the point's label (points.LABEL_*, in the
# padding byte after return_type) and the candidate id of its cluster (-1 for none).
LABELLED_POINT_DTYPE = np.dtype(
    {
        'names': ['x', 'y', 'z', 'intensity', 'ring', 'return_type', 'label', 'time',
                  'cluster_id'],
        'formats': ['<f4', '<f4', '<f4', '<f4', '<u2', 'u1', 'u1', '<f4', '<i4'],
        'offsets': [0, 4, 8, 12, 16, 18, 19, 20, 24],
        'itemsize': 28,
    }
)

# --- tracks (DiagnosticArray; status name 'track/<id>', message = class name) -----------
TRACK_STATUS_MOVING = 'moving'
TRACK_STATUS_STOPPING = 'stopping'
TRACK_STATUS_SITTING = 'sitting'
TRACK_KEYS = (
    'id',  # int, stable for the track's life
    'class',  # worker | bucket | vehicle | static | other (vote over history)
    'x_m', 'y_m', 'z_m',  # centroid in odom
    'vx_mps', 'vy_mps',  # velocity in odom
    'size_x_m', 'size_y_m', 'size_z_m',  # box size
    'height_m',  # top above ground (smoothed)
    'status',  # moving | stopping | sitting
    'occluded',  # true when the position is predicted (no detection this revolution)
    'confirmed',  # true once M of N detections
    'age_s',  # since the track was born
    'last_seen_ns',  # stamp of the last associated detection
    'pos_std_m',  # sqrt of the mean positional variance
)

# --- BLE sightings (DiagnosticArray; status name 'beacon/<uuid>/<major>/<minor>') --------
SIGHTING_KEYS = (
    'uuid', 'major', 'minor',
    'address',  # BLE address
    'rssi_dbm',  # this advertisement
    'smoothed_rssi_dbm',  # per-beacon smoothed
    'tx_power_dbm',  # used for ranging (registry calibration or measured power)
    'distance_m',  # D = 10^((TxPower - RSS) / (10 n)) on the smoothed RSSI
    'worker_id',  # from the registry; '' when unknown
    'known',  # true when the beacon is in the registry
    'stamp_ns',  # vehicle-clock receive time
)

# --- identities (added to TRACK_KEYS on identified_tracks) --------------------------------
IDENTITY_MATCHED = 'MATCHED'
IDENTITY_AMBIGUOUS = 'AMBIGUOUS'
IDENTITY_NO_CANDIDATE = 'NO_CANDIDATE'
IDENTITY_STALE = 'STALE'
IDENTITY_KEYS = (
    'identity',  # MATCHED | AMBIGUOUS | NO_CANDIDATE | STALE
    'identity_confidence',  # 0..1
    'worker_id', 'worker_name', 'role',  # '' unless MATCHED
    'beacon',  # '<uuid>/<major>/<minor>' or ''
)
# A beacon with no track is reported as status 'beacon/<uuid>/<major>/<minor>' with keys
# worker_id, worker_name, distance_m, identity = NO_CANDIDATE.

# --- alerts (DiagnosticArray) --------------------------------------------------------------
ALERT_CLEAR = 'CLEAR'
ALERT_CAUTION = 'CAUTION'
ALERT_DANGER = 'DANGER'
ALERT_FAULT = 'FAULT'
ALERT_LEVELS = (ALERT_CLEAR, ALERT_CAUTION, ALERT_DANGER, ALERT_FAULT)
# DiagnosticStatus.level per alert level: OK, WARN, ERROR, STALE.
ALERT_DIAG_LEVEL = {ALERT_CLEAR: 0, ALERT_CAUTION: 1, ALERT_DANGER: 2, ALERT_FAULT: 3}
OVERALL_STATUS_NAME = 'cw_safety/overall'
OVERALL_KEYS = (
    'level',  # CLEAR | CAUTION | DANGER | FAULT (also the message)
    'protection',  # ok | degraded
    'faults',  # comma-separated stale inputs: points, odom, tracks, identities
    'n_agents',
    'revolution_stamp_ns',  # stamp of the revolution this decision describes
    'machine_state',  # operated | stopped (the machine modifier)
)
AGENT_KEYS = (  # status name 'agent/<track_id>'
    'track_id', 'worker_id', 'worker_name', 'identity',
    'zone', 'zone_category',  # name and outdoor | semi_outdoor | semi_underground | underground
    'level',  # CLEAR | CAUTION | DANGER
    'distance_to_bucket_m', 'time_to_entry_s',
    'x_m', 'y_m',  # odom
    'status',  # moving | stopping | sitting (from the track)
    'lost',  # true while the track is gone and its level is held (alert.lost_hold_s)
)

# --- zones (latched DiagnosticArray; status name 'zone/<name>') ---------------------------
ZONE_CATEGORIES = ('outdoor', 'semi_outdoor', 'semi_underground', 'underground')
ZONE_KEYS = ('name', 'category', 'alert_level', 'source', 'frame_id', 'wkt')

# --- activities (DiagnosticArray; status name 'activity/<kind>/<agent_id>') ---------------
ACTIVITY_KEYS = ('kind', 'agent_id', 'subject', 'state', 'start_ns')
# Activity kinds (the 'kind' key; also the simulator's truth event kinds and the scorecard's)
ACTIVITY_NEAR_MACHINE = 'alerted_near_construction_vehicle'
ACTIVITY_IN_PIT = 'working_in_pit'
ACTIVITY_ELEVATOR_GET_ON_OFF = 'getting_on_off_elevator'
ACTIVITY_WAITING_ELEVATOR = 'waiting_for_elevator'  # standing still in front of an elevator door
ACTIVITY_CALLING_ELEVATOR = 'calling_elevator'
ACTIVITY_SITTING = 'sitting'
ACTIVITY_DOOR = 'door'  # a door modifier opened / closed (truth event; not an agent activity)
ACTIVITY_KINDS = (ACTIVITY_NEAR_MACHINE, ACTIVITY_IN_PIT, ACTIVITY_ELEVATOR_GET_ON_OFF,
                  ACTIVITY_WAITING_ELEVATOR, ACTIVITY_CALLING_ELEVATOR, ACTIVITY_SITTING)

# --- simulator ground truth (DiagnosticArray; status name 'truth/<object_id>') ------------
TRUTH_KEYS = (
    'object_id', 'class', 'x_m', 'y_m', 'z_m', 'yaw_rad', 'size_x_m', 'size_y_m', 'size_z_m',
    'posture', 'zone', 'beacon',
)


def beacon_key(uuid: str, major: int, minor: int) -> str:
    """The contract's beacon identifier '<uuid>/<major>/<minor>' (uuid lower-case, dashed)."""
    return f'{uuid.lower()}/{int(major)}/{int(minor)}'
