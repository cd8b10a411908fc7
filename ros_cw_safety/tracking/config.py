"""Configuration of the worker tracker (frozen, validated; ROS parameters mirror the fields)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ros_cw_safety.config import meta, validate
from ros_cw_safety.errors import ConfigError

ASSOCIATION_HUNGARIAN = 'hungarian'
ASSOCIATION_NEAREST = 'nearest'


@dataclass(frozen=True)
class TrackerConfig:
    """Constant-velocity Kalman tracker with gated global assignment and an occlusion hold."""

    association: str = field(default=ASSOCIATION_HUNGARIAN, metadata=meta(
        'hungarian: global assignment on the gated Mahalanobis cost; nearest: the papers\' '
        'nearest-cluster association (greedy, Euclidean), kept as a baseline.',
        choices=(ASSOCIATION_HUNGARIAN, ASSOCIATION_NEAREST)))
    confirmed_first: bool = field(default=True, metadata=meta(
        'Hungarian in two stages: confirmed tracks take their detections first, tentative '
        'tracks the rest (a fragment of a split worker must not win its detection).'))
    gate_chi2: float = field(default=13.8, metadata=meta(
        'Innovation gate on the squared Mahalanobis distance (2 DoF; 13.8 = 99.9 %).',
        min=1.0, max=100.0))
    max_gate_m: float = field(default=2.5, metadata=meta(
        'Hard limit on the distance between a prediction and a detection, m.', min=0.1))
    nearest_gate_m: float = field(default=1.5, metadata=meta(
        'Gate of the nearest-cluster baseline, m.', min=0.1))
    measurement_std_m: float = field(default=0.2, metadata=meta(
        'Standard deviation of a cluster centroid, m (occlusion shifts centroids).', min=0.001))
    process_accel_std_mps2: float = field(default=1.0, metadata=meta(
        'White-noise acceleration of the constant-velocity model, m/s^2 (2.0 widened the gates: '
        'on fixed_site with odometry poses parts labelled worker formed tracks, MOTA 0.87 -> '
        '0.76: bench_tracker_sim.py).', min=0.001))
    status_accel_std_mps2: float = field(default=2.0, metadata=meta(
        'White-noise acceleration of a second constant-velocity filter on the same detections '
        'whose speed drives only the status: a worker starts and stops within about a second, '
        'and the tracking filter\'s speed lagged; 0: the status uses the tracking filter, '
        'm/s^2.', min=0.0))
    initial_velocity_std_mps: float = field(default=1.5, metadata=meta(
        'Velocity standard deviation of a new track, m/s.', min=0.01))
    confirm_hits: int = field(default=3, metadata=meta(
        'M of the M-of-N confirmation: detections needed to confirm a track.', min=1, max=50))
    confirm_window: int = field(default=5, metadata=meta(
        'N of the M-of-N confirmation: revolutions in which M detections must fall.',
        min=1, max=100))
    worker_recent_window: int = field(default=10, metadata=meta(
        'N of the recent worker vote: revolutions looked back on (see worker_recent_hits).',
        min=1, max=60))
    worker_recent_hits: int = field(default=8, metadata=meta(
        'A track labelled worker in this many of its last worker_recent_window revolutions is '
        'a worker whatever the vote over its history (a worker seen in part for seconds, legs '
        'hidden, had a track voted other that stayed other once he was seen whole: fixed_site '
        'w4 in the motion area without DANGER for 3 s; 3 of 5 also turned machine parts into '
        'workers: false DANGER 1/2/1 -> 4/5/5 on seeds 0-2); 0 disables.', min=0, max=60))
    occlusion_hold_s: float = field(default=3.0, metadata=meta(
        'How long a confirmed track coasts (predicted, flagged occluded) without a detection '
        'before it is deleted, s (a worker behind a truck; Autoware\'s 1 s is too short; a '
        'longer occlusion is bridged by the re-identification, and 4 s coasted further off '
        'the hidden worker: bench_tracker_sim.py).',
        min=0.0, max=60.0))
    reid_window_s: float = field(default=30.0, metadata=meta(
        'A confirmed track deleted after its occlusion hold keeps its id this long: a track '
        'that becomes a confirmed worker (at confirmation, or later when its class vote turns to '
        'worker) where that worker could have walked to takes the '
        'id back (a worker behind a truck for 20 s keeps one identity); 0 disables, s.',
        min=0.0, max=600.0))
    reid_probation_s: float = field(default=5.0, metadata=meta(
        'A re-identified track whose class vote leaves worker this soon after it took a lost '
        'worker\'s id gives the id back (a machine part labelled worker for a while must not '
        'keep the id of the worker it stole it from: 3.1 s in a fixed_site graph run), s.',
        min=0.0, max=60.0))
    reid_speed_mps: float = field(default=1.5, metadata=meta(
        'Walking speed bounding how far a lost worker can have gone, m/s (0.5 missed a worker '
        'who turned the corner behind the truck, 3.3 m in 3.8 s in a fixed_site graph run, and '
        '1.0 one behind the counterweight, 5.4 m in 4.5 s on backhoe_swing).', min=0.1))
    reid_slack_m: float = field(default=1.0, metadata=meta(
        'Distance added to the walking bound of the re-identification, m.', min=0.0))
    reid_max_m: float = field(default=8.0, metadata=meta(
        'Farthest a re-identified track may be from where the lost worker was last seen, '
        'however long ago (a part near the machine labelled worker must not take the id of a '
        'worker hidden across the site), m.', min=0.0))
    coast_scenery_gate_m: float = field(default=0.7, metadata=meta(
        'A coasting worker track takes a detection the extraction labels static or vehicle '
        'only within this distance of its prediction: farther, it would carry the worker\'s '
        'class vote onto a truck\'s corner or the machine (fixed_site: a worker track stayed '
        'on the truck for 8 s, a false DANGER; bench_tracker_sim.py --alerts, seeds 0-2: '
        'MOTA 0.83/0.75/0.79 -> 0.87/0.85/0.90, 0 identity switches); a value of max_gate_m '
        'or more disables, m.', min=0.0))
    max_coast_std_m: float = field(default=5.0, metadata=meta(
        'A coasting track whose position std exceeds this is deleted early, m.', min=0.1))
    coast_shadow_test: bool = field(default=True, metadata=meta(
        'A coasting track whose prediction lies in no candidate\'s shadow (nothing seen nearer '
        'in its azimuth) and not below the lowest laser stops there: the worker would be seen '
        'there, so he stopped or turned out of sight (fixed_site: w2 crouching in the pit, '
        'the track drifted 1 m across it). bench_tracker_sim.py, pooled MOTA fixed_site seeds '
        '0-4 0.882 -> 0.892, backhoe_swing seeds 0-2 0.938 -> 0.946, crowded unchanged.'))
    coast_shadow_margin_m: float = field(default=0.3, metadata=meta(
        'A shadow is widened by this at the track\'s range (a person\'s half width), m.',
        min=0.0, max=2.0))
    coast_shadow_depth_m: float = field(default=0.2, metadata=meta(
        'An occluder must be at least this much nearer the sensor than the track, m.',
        min=0.0, max=5.0))
    coast_blind_elevation_deg: float = field(default=-13.5, metadata=meta(
        'A track whose top is seen below this elevation (sensor frame) is out of every laser\'s '
        'sight: the VLP-16\'s lowest laser is at -15 deg, and a top less than 1.5 deg above '
        'it meets one laser at most (crowded: a worker walking towards the machine under the '
        'scanner 3 m up vanishes 5 m from it and walks on), deg.', min=-90.0, max=90.0))
    coast_velocity_decay_per_s: float = field(default=0.3, metadata=meta(
        'Fraction of the velocity lost per second while coasting out of sight behind anything '
        'but scenery (another person, below the lowest laser): people hidden in a group stop '
        'and turn with it (crowded: 0 gives MOTA 0.892 -> 0.887).', min=0.0, max=1.0))
    coast_scenery_decay_per_s: float = field(default=0.0, metadata=meta(
        'The same in the shadow of scenery (a candidate labelled static or vehicle): a worker '
        'walking behind a parked truck walks on (fixed_site w3, 8 m behind the truck at '
        '0.9 m/s: with 0.3 his coasted track fell 1 m behind in 3 s). bench_tracker_sim.py, '
        'pooled MOTA fixed_site seeds 0-4 0.892 -> 0.918 with 0.3 -> 0, 5 -> 3 identity '
        'switches; backhoe_swing, crowded unchanged; elevator_hall 0.751 -> 0.723 (people '
        'walking into a lift stop inside it).', min=0.0, max=1.0))
    coast_open_grace_s: float = field(default=0.3, metadata=meta(
        'A coasting track keeps its velocity this long whatever the shadows: the extraction '
        'misses a worker in plain view for a revolution or three, s.', min=0.0, max=10.0))
    max_speed_worker_mps: float = field(default=3.5, metadata=meta(
        'Speed limit of a worker; a detection implying more is a spike, m/s.', min=0.1))
    max_speed_bucket_mps: float = field(default=8.0, metadata=meta(
        'Speed limit of the bucket, m/s.', min=0.1))
    max_speed_vehicle_mps: float = field(default=12.0, metadata=meta(
        'Speed limit of a vehicle, m/s.', min=0.1))
    max_speed_static_mps: float = field(default=1.0, metadata=meta(
        'Speed limit of a static object (its detections still jitter), m/s.', min=0.1))
    max_speed_other_mps: float = field(default=8.0, metadata=meta(
        'Speed limit of unknown and other objects, m/s.', min=0.1))
    moving_speed_mps: float = field(default=0.35, metadata=meta(
        'Speed above which a track becomes moving, m/s.', min=0.0))
    stopping_speed_mps: float = field(default=0.25, metadata=meta(
        'Speed below which a moving track becomes stopping (hysteresis), m/s.', min=0.0))
    speed_smoothing_s: float = field(default=0.0, metadata=meta(
        'Time constant of an extra low-pass of the Kalman speed for the status, s (0: none; '
        'the filter is smooth enough, a low-pass made the status lag the truth).', min=0.0))
    height_smoothing_s: float = field(default=0.3, metadata=meta(
        'Time constant of the height and size low-pass, s.', min=0.0))
    standing_height_m: float = field(default=1.5, metadata=meta(
        'Least standing height assumed for a worker, m (reference for sitting).', min=0.5))
    sitting_height_ratio: float = field(default=0.75, metadata=meta(
        'A still worker lower than this fraction of its standing height is sitting.',
        min=0.1, max=1.0))
    standing_height_ratio: float = field(default=0.85, metadata=meta(
        'A sitting worker higher than this fraction of its standing height stands again '
        '(hysteresis).', min=0.1, max=1.0))
    sitting_max_height_m: float = field(default=1.2, metadata=meta(
        'A still worker is sitting or crouching only below this height too, m (the tallest '
        'height seen overshoots: a banksman standing still must not flicker to sitting).',
        min=0.3, max=2.5))
    standing_min_height_m: float = field(default=1.3, metadata=meta(
        'A sitting worker stands again above this height (or the ratio), m.', min=0.3,
        max=2.5))
    max_backwards_s: float = field(default=1.0, metadata=meta(
        'A stamp older than the last update by more than this is a replay restart (reset); '
        'less is a late message (dropped), s.', min=0.0))
    compensate_scan_time: bool = field(default=True, metadata=meta(
        'Move each candidate with the sensor pose at the instant the rotor pointed at it (its '
        'azimuth from the revolution cut), not the revolution stamp\'s: at a 30 deg/s swing a '
        'candidate 10 m away is otherwise up to 0.5 m off. Needs the odometry twist.'))
    revolution_s: float = field(default=0.1, metadata=meta(
        'Duration of one revolution (VLP-16 at 600 rpm: 0.1), s.', min=0.01, max=1.0))
    cut_azimuth_deg: float = field(default=0.0, metadata=meta(
        'Azimuth at which the driver cuts revolutions (its cut_angle_deg), deg.',
        min=0.0, max=360.0))
    report_tentative: bool = field(default=False, metadata=meta(
        'Also report tentative (unconfirmed) tracks.'))
    trail_length: int = field(default=20, metadata=meta(
        'Positions kept per track for the marker trail.', min=0, max=1000))

    def __post_init__(self) -> None:
        validate(self)
        if self.confirm_hits > self.confirm_window:
            raise ConfigError(
                f'confirm_hits: must be <= confirm_window ({self.confirm_window}), '
                f'got {self.confirm_hits}')
        if self.worker_recent_hits > self.worker_recent_window:
            raise ConfigError(
                f'worker_recent_hits: must be <= worker_recent_window '
                f'({self.worker_recent_window}), got {self.worker_recent_hits}')
        if self.stopping_speed_mps > self.moving_speed_mps:
            raise ConfigError(
                f'stopping_speed_mps: must be <= moving_speed_mps ({self.moving_speed_mps}), '
                f'got {self.stopping_speed_mps}')
        if self.sitting_max_height_m > self.standing_min_height_m:
            raise ConfigError(
                'sitting_max_height_m: must be <= standing_min_height_m '
                f'({self.standing_min_height_m}), got {self.sitting_max_height_m}')
        if self.sitting_height_ratio > self.standing_height_ratio:
            raise ConfigError(
                'sitting_height_ratio: must be <= standing_height_ratio '
                f'({self.standing_height_ratio}), got {self.sitting_height_ratio}')
