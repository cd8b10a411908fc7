"""
Config of the geofence: machine geometry, motion area, alert logic, input staleness, pit.

Every field is one ROS parameter of the ``geofence`` node (sections become dotted names,
``machine.danger_radius_m``); defaults suit a 13 t class backhoe with the VLP-16 on the cab.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ros_cw_safety.config import meta, validate


@dataclass(frozen=True)
class MachineConfig:
    """The backhoe as the geofence sees it (frame ``base_link``: swing centre, cab heading)."""

    sensor_offset_x_m: float = field(default=0.8, metadata=meta(
        'Sensor position relative to the swing centre, forward along the upper structure.',
        min=-10.0, max=10.0))
    sensor_offset_y_m: float = field(default=0.6, metadata=meta(
        'Sensor position relative to the swing centre, to the left of the upper structure.',
        min=-10.0, max=10.0))
    sensor_yaw_offset_rad: float = field(default=0.0, metadata=meta(
        'Sensor yaw relative to the upper structure heading (0 = sensor x looks along the arm).',
        min=-3.1416, max=3.1416))
    body_length_m: float = field(default=4.2, metadata=meta(
        'Length of the upper structure footprint, centred on the swing centre.',
        min=0.5, max=20.0))
    body_width_m: float = field(default=2.6, metadata=meta(
        'Width of the upper structure footprint.', min=0.5, max=10.0))
    tail_swing_radius_m: float = field(default=2.3, metadata=meta(
        'Radius swept by the counterweight: a disc of this radius is always in the motion area.',
        min=0.0, max=10.0))
    arm_width_m: float = field(default=1.0, metadata=meta(
        'Width of the boom, arm and bucket strip from the swing centre to the bucket.',
        min=0.1, max=5.0))
    max_reach_m: float = field(default=8.5, metadata=meta(
        'Horizontal reach of the bucket tip from the swing centre at full extension (spec '
        'sheet): assumed along the heading when no bucket track is fresh (fail safe), and the '
        'largest radius of the swing circle.',
        min=0.5, max=30.0))
    min_reach_m: float = field(default=2.0, metadata=meta(
        'A bucket track closer than this to the swing centre is ignored (sensor self-returns).',
        min=0.0, max=10.0))
    bucket_reach_tolerance_m: float = field(default=0.5, metadata=meta(
        'A bucket track farther than max_reach_m plus this from the swing centre is ignored: '
        'it is no bucket (a worker beyond the reach classed as bucket for a few revolutions '
        'would stretch the arm, and the motion area with it, out to him).',
        min=0.0, max=10.0))
    bucket_stale_s: float = field(default=1.0, metadata=meta(
        'A bucket track not seen for this long no longer gives the reach.', min=0.05, max=30.0))
    operating_swing_rate_rad_s: float = field(default=0.05, metadata=meta(
        'Swing rate above which the machine counts as operated.', min=0.0, max=5.0))
    operating_bucket_speed_mps: float = field(default=0.25, metadata=meta(
        'Bucket speed above which the machine counts as operated.', min=0.0, max=10.0))
    operating_travel_speed_mps: float = field(default=0.1, metadata=meta(
        'Travel speed above which the machine counts as operated.', min=0.0, max=10.0))
    operating_hold_s: float = field(default=5.0, metadata=meta(
        'The machine stays "operated" this long after its last motion.', min=0.0, max=600.0))
    odom_rate_hold_s: float = field(default=0.5, metadata=meta(
        'The swing rate from odometry is used to tell machine parts from people for this long '
        'after its odometry stamp (tracks often arrive before their revolution\'s odometry); '
        'older, only the bucket\'s turn counts, s.', min=0.05, max=5.0))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class MotionAreaConfig:
    """The semi-outdoor zone: the region swept by the machine over the recent past."""

    history_s: float = field(default=30.0, metadata=meta(
        'Recent past whose swept region forms the motion area (one dig-swing-dump cycle).',
        min=0.5, max=600.0))
    chunk_s: float = field(default=1.0, metadata=meta(
        'Swept region is cached per chunk of this length (speed only).', min=0.1, max=60.0))
    margin_m: float = field(default=0.3, metadata=meta(
        'Margin added around the swept region.', min=0.0, max=10.0))
    keyframe_yaw_rad: float = field(default=0.03, metadata=meta(
        'A new pose enters the history when the swing changed this much ...', min=0.001, max=1.0))
    keyframe_move_m: float = field(default=0.15, metadata=meta(
        '... or the bucket or swing centre moved this far ...', min=0.01, max=5.0))
    keyframe_period_s: float = field(default=0.5, metadata=meta(
        '... or this long passed.', min=0.05, max=60.0))
    swing_circle: bool = field(default=True, metadata=meta(
        'Add the full swing circle at the recent reach: a slewing machine can turn to any side '
        'at any time, so the swept sector alone is not safe.'))
    swing_circle_full_reach: bool = field(default=True, metadata=meta(
        'The swing circle at machine.max_reach_m (the arm can be stretched out at any moment) '
        'instead of the largest bucket reach seen recently; with the recent reach a worker '
        'walking in was alerted up to 3 s late on backhoe_swing (the bucket was held at 3.5 m).'))
    simplify_m: float = field(default=0.05, metadata=meta(
        'Tolerance of the published fence polygon.', min=0.0, max=1.0))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class AlertConfig:
    """Levels, hysteresis and debounce of the per-agent alert state machine."""

    danger_radius_m: float = field(default=1.5, metadata=meta(
        'DANGER within this horizontal distance of the bucket.', min=0.0, max=30.0))
    caution_buffer_m: float = field(default=2.0, metadata=meta(
        'CAUTION within this distance outside the motion area.', min=0.0, max=30.0))
    caution_time_to_entry_s: float = field(default=2.0, metadata=meta(
        'CAUTION when the track heads into the motion area within this time.',
        min=0.0, max=30.0))
    min_speed_mps: float = field(default=0.2, metadata=meta(
        'Slower tracks get no time-to-entry (noise on a standing worker).', min=0.0, max=5.0))
    hysteresis_m: float = field(default=0.3, metadata=meta(
        'A level raised by a fence is kept until the agent is this far back outside it.',
        min=0.0, max=5.0))
    enter_revolutions: int = field(default=1, metadata=meta(
        'Consecutive revolutions a higher level must hold before it is raised.', min=1, max=20))
    exit_hold_s: float = field(default=1.0, metadata=meta(
        'A lower level must hold this long before the alert is lowered.', min=0.0, max=60.0))
    lost_hold_s: float = field(default=1.0, metadata=meta(
        'An agent whose track disappears keeps its level this long.', min=0.0, max=60.0))
    require_confirmed: bool = field(default=True, metadata=meta(
        'Only confirmed tracks are agents (M of N detections in the tracker).'))
    agent_classes: tuple[str, ...] = field(default=('worker',), metadata=meta(
        'Track classes treated as agents (people).'))
    max_person_height_m: float = field(default=2.2, metadata=meta(
        'A track taller than this is no person (the boom or bucket seen as a worker for a few '
        'revolutions, a truck side): it is not an agent. Workers measure 0.4-2.05 m in the '
        'simulator runs.', min=1.0, max=5.0))
    machine_part_filter: bool = field(default=True, metadata=meta(
        'A worker track that appeared inside the motion area (it did not walk in from outside) '
        'on the machine itself (upper structure outline or boom/arm strip, around the arm '
        'heading) and moving rigidly with the swing is a machine part, not an agent. Real '
        'entries come from outside and are never filtered.'))
    machine_part_margin_m: float = field(default=0.5, metadata=meta(
        'Margin around the body outline and the arm strip for the machine-part filter.',
        min=0.0, max=3.0))
    machine_part_rigid_mps: float = field(default=0.6, metadata=meta(
        'Largest difference between the track velocity and the swing velocity (omega x r) '
        'at its position for the track to count as moving with the machine.',
        min=0.0, max=5.0))
    machine_part_min_speed_mps: float = field(default=0.3, metadata=meta(
        'The machine-part filter needs this much motion (the swing speed at the track, or the '
        "track's own speed next to the swing centre); a still track is kept as a person.",
        min=0.0, max=5.0))
    bucket_danger_when_stopped: bool = field(default=False, metadata=meta(
        'DANGER near the bucket even while the machine is stopped.'))

    def __post_init__(self) -> None:
        validate(self)
        if not self.agent_classes:
            from ros_cw_safety.errors import ConfigError

            raise ConfigError('alert.agent_classes: needs at least one track class')


@dataclass(frozen=True)
class StalenessConfig:
    """Age limits of the inputs the decision needs: beyond them the alert is FAULT."""

    points_s: float = field(default=0.3, metadata=meta(
        'Point cloud age limit (revolutions every 0.1 s).', min=0.05, max=30.0))
    odom_s: float = field(default=0.4, metadata=meta('Odometry age limit.', min=0.05, max=30.0))
    tracks_s: float = field(default=0.4, metadata=meta('Tracks age limit.', min=0.05, max=30.0))
    identities_s: float = field(default=3.0, metadata=meta(
        'Identity age limit; stale identities are listed in faults but never lower protection '
        '(tracks still alert without names).', min=0.1, max=60.0))
    check_period_s: float = field(default=0.05, metadata=meta(
        'Period of the staleness check (the fault reaction time adds this).', min=0.01, max=1.0))
    require_points: bool = field(default=True, metadata=meta(
        'Points are a needed input (false only for replaying tracks alone).'))
    require_odom: bool = field(default=True, metadata=meta(
        'Odometry is a needed input (false for a fixed scanner without odometry).'))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class PitConfig:
    """The semi-underground zone from ground lying below the site's ground level."""

    cell_m: float = field(default=0.5, metadata=meta('Grid cell size.', min=0.1, max=5.0))
    half_extent_m: float = field(default=40.0, metadata=meta(
        'Grid half size around the odom origin.', min=5.0, max=200.0))
    min_depth_m: float = field(default=0.5, metadata=meta(
        'Ground this far below the site level is pit.', min=0.1, max=20.0))
    min_points: int = field(default=3, metadata=meta(
        'Points below the level a cell needs per cloud to count as seen deep.', min=1, max=1000))
    min_hits: int = field(default=3, metadata=meta(
        'Clouds in which a cell must be seen deep before it is pit.', min=1, max=1000))
    min_area_m2: float = field(default=1.0, metadata=meta(
        'Smaller deep patches are noise, not pits.', min=0.0, max=1000.0))
    max_below_m: float = field(default=6.0, metadata=meta(
        'Points further below the site level are reflections, not ground.', min=0.5, max=50.0))
    update_period_s: float = field(default=1.0, metadata=meta(
        'Clouds are folded into the pit map at most this often.', min=0.0, max=60.0))
    site_ground_z_m: float = field(default=float('nan'), metadata=meta(
        'Site ground level in odom; NaN = estimated as the median ground height.'))

    def __post_init__(self) -> None:
        # NaN is the documented "estimate it" value; validate() refuses non-finite floats.
        site = self.site_ground_z_m
        object.__setattr__(self, 'site_ground_z_m', 0.0)
        validate(self)
        object.__setattr__(self, 'site_ground_z_m', float(site))


@dataclass(frozen=True)
class GeofenceConfig:
    """Everything the ``geofence`` node reads from its ROS parameters."""

    zones_file: str = field(default='zones.yaml', metadata=meta(
        'Zones YAML; a relative path is looked up in the package config folder.'))
    publish_rate_hz: float = field(default=10.0, metadata=meta(
        'Fixed alert publication rate (plus one message at once on every change).',
        min=1.0, max=100.0))
    zones_min_period_s: float = field(default=0.5, metadata=meta(
        'Changed zones are republished at most this often.', min=0.0, max=60.0))
    transgression_log: str = field(default='~/.ros/cw_safety/transgressions.jsonl', metadata=meta(
        'Append-only transgression log (JSON lines); empty disables it.'))
    sensor_diagnostics: tuple[str, ...] = field(default=('vlp16_driver',), metadata=meta(
        '/diagnostics status names whose ERROR or STALE means protection is lost.'))
    max_backwards_s: float = field(default=1.0, metadata=meta(
        'Tracks stamped more than this before the last decided revolution are a new timeline '
        '(replay restart, clock jump): the engine restarts instead of ignoring them; less is a '
        'late copy (dropped), s.', min=0.0))
    machine: MachineConfig = field(default_factory=MachineConfig)
    motion_area: MotionAreaConfig = field(default_factory=MotionAreaConfig)
    alert: AlertConfig = field(default_factory=AlertConfig)
    staleness: StalenessConfig = field(default_factory=StalenessConfig)
    pit: PitConfig = field(default_factory=PitConfig)

    def __post_init__(self) -> None:
        validate(self)
