"""
Configuration of the extraction (frozen dataclasses; ROS parameters mirror the fields).

Sections: ``range_image``, ``ground``, ``clustering``, ``classify``, ``machine``,
``background``. Heights are metres above the local ground unless named otherwise; ranges are
horizontal distances from the sensor in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ros_cw_safety.config import meta, validate
from ros_cw_safety.errors import ConfigError


@dataclass(frozen=True)
class RangeImageConfig:
    """Projection of a revolution into the 16-row range image."""

    azimuth_resolution_deg: float = field(
        default=0.2, metadata=meta('Column width of the range image (0.2 deg at 600 rpm).',
                                   min=0.05, max=2.0))
    min_range_m: float = field(
        default=0.8, metadata=meta('Points closer than this (machine body, cab) are ignored.',
                                   min=0.0, max=20.0))
    max_range_m: float = field(
        default=100.0, metadata=meta('Points farther than this are ignored.', min=1.0,
                                     max=300.0))

    def __post_init__(self) -> None:
        validate(self)
        if self.max_range_m <= self.min_range_m:
            raise ConfigError('max_range_m: must be greater than min_range_m')


@dataclass(frozen=True)
class GroundConfig:
    """Major plane (robust fit) and local ground (polar cells) parameters."""

    sensor_height_m: float = field(
        default=2.0, metadata=meta('Prior: height of the sensor above the ground.',
                                   min=0.1, max=20.0))
    prior_roll_deg: float = field(
        default=0.0, metadata=meta('Prior: sensor roll relative to the ground.', min=-45.0,
                                   max=45.0))
    prior_pitch_deg: float = field(
        default=0.0, metadata=meta('Prior: sensor pitch relative to the ground.', min=-45.0,
                                   max=45.0))
    prior_band_m: float = field(
        default=1.0, metadata=meta('Plane-fit candidates lie within this of the prior plane.',
                                   min=0.05, max=10.0))
    max_tilt_deg: float = field(
        default=15.0, metadata=meta('Largest angle between fitted and prior plane normals.',
                                    min=0.5, max=60.0))
    ransac_iterations: int = field(
        default=64, metadata=meta('MSAC hypotheses per revolution.', min=4, max=4096))
    refit_revolutions: int = field(
        default=9, metadata=meta('Revolutions between MSAC rounds whose plane is the previous '
                                 'one refined by least squares (0: MSAC every revolution).',
                                 min=0, max=1000))
    ransac_sample_points: int = field(
        default=1500, metadata=meta('Points the MSAC scores each hypothesis on.', min=50,
                                    max=100000))
    plane_inlier_m: float = field(
        default=0.12, metadata=meta('MSAC inlier distance of the major plane.', min=0.01,
                                    max=1.0))
    sectors: int = field(
        default=180, metadata=meta('Azimuth sectors of the local-ground grid.', min=8,
                                   max=1800))
    radial_edges_m: tuple[float, ...] = field(
        default=(0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.5, 14.0, 15.5,
                 17.0, 19.0, 21.0, 23.5, 26.0, 29.0, 32.0, 36.0, 40.0, 45.0, 50.0, 60.0, 70.0,
                 85.0, 100.0, 300.0),
        metadata=meta('Edges of the concentric local-ground rings, m (increasing).'))
    seed_band_m: float = field(
        default=0.25, metadata=meta('Cell seeds: points within this above the cell minimum.',
                                    min=0.02, max=2.0))
    ground_threshold_m: float = field(
        default=0.2, metadata=meta('A point within this above its local ground is ground.',
                                   min=0.02, max=1.0))
    below_ground_m: float = field(
        default=1.0, metadata=meta('Points more than this below local ground are noise.',
                                   min=0.1, max=20.0))
    seed_height_m: float = field(
        default=0.2, metadata=meta('Cells no higher than this above the major plane seed '
                                    'the ground (pits below it are ground).', min=0.02,
                                    max=5.0))
    max_slope_deg: float = field(
        default=30.0, metadata=meta('Steepest ground slope (cell plane and between cells).',
                                    min=1.0, max=80.0))
    join_slope_deg: float = field(
        default=10.0, metadata=meta('Largest unexplained slope between the centroids of '
                                    'adjacent ground cells (beyond their own planes).',
                                    min=0.0, max=80.0))
    step_m: float = field(
        default=0.25, metadata=meta('Height step allowed between adjacent ground cells.',
                                    min=0.0, max=2.0))
    max_cell_rms_m: float = field(
        default=0.1, metadata=meta('Cells whose plane residual exceeds this are not ground.',
                                   min=0.005, max=1.0))
    vertical_angle_deg: float = field(
        default=50.0, metadata=meta('Range-image segments steeper than this are object '
                                    'surfaces, not ground.', min=10.0, max=89.0))
    slope_regularisation: float = field(
        default=0.05, metadata=meta('Ridge weight pulling sparse cells towards level (m^2).',
                                    min=0.0, max=100.0))

    def __post_init__(self) -> None:
        validate(self)
        edges = tuple(float(e) for e in self.radial_edges_m)
        object.__setattr__(self, 'radial_edges_m', edges)
        rising = all(b > a for a, b in zip(edges, edges[1:], strict=False))
        if len(edges) < 2 or not rising or edges[0] < 0:
            raise ConfigError('radial_edges_m: must be at least two increasing values >= 0')


@dataclass(frozen=True)
class ClusteringConfig:
    """Voxel region growing (26-neighbour) with a range-image vertical pass."""

    voxel_size_m: float = field(
        default=0.25, metadata=meta('Edge of the clustering voxels.', min=0.02, max=2.0))
    max_range_m: float = field(
        default=60.0, metadata=meta('Objects beyond this are not clustered.', min=1.0,
                                    max=300.0))
    max_height_m: float = field(
        default=6.0, metadata=meta('Points higher than this above ground are ignored '
                                   '(overhangs, trees).', min=0.5, max=50.0))
    vertical_gap_factor: float = field(
        default=1.6, metadata=meta('Range-image pass: link vertically adjacent points closer '
                                   'than this times the ring spacing at their range.',
                                   min=0.0, max=10.0))
    merge_gap_m: float = field(
        default=0.15, metadata=meta('Merge person-sized clusters stacked over one footprint '
                                    '(boxes within this horizontally); negative: off.',
                                    min=-1.0, max=2.0))
    merge_vertical_gap_m: float = field(
        default=1.0, metadata=meta('Largest vertical gap between merged stacked clusters.',
                                   min=0.0, max=5.0))
    merge_max_footprint_m: float = field(
        default=1.2, metadata=meta('Only clusters no wider than this are merged.', min=0.1,
                                   max=20.0))
    min_points: int = field(
        default=4, metadata=meta('Smallest candidate, points.', min=1, max=100000))
    max_points: int = field(
        default=200000, metadata=meta('Largest candidate, points.', min=1))

    def __post_init__(self) -> None:
        validate(self)
        if self.max_points < self.min_points:
            raise ConfigError('max_points: must be >= min_points')


@dataclass(frozen=True)
class ClassifyConfig:
    """Geometric constraints of the classes."""

    worker_min_height_m: float = field(
        default=0.6, metadata=meta('Lowest worker (crouching).', min=0.1, max=3.0))
    worker_max_height_m: float = field(
        default=2.4, metadata=meta('Tallest worker (with helmet, arm raised).', min=0.5,
                                   max=4.0))
    worker_max_footprint_m: float = field(
        default=1.0, metadata=meta('Largest horizontal box side of a worker.', min=0.2,
                                   max=5.0))
    worker_min_width_m: float = field(
        default=0.18, metadata=meta('Narrowest worker across the line of sight (thinner is '
                                    'a post).', min=0.0, max=2.0))
    worker_min_ring_width_m: float = field(
        default=0.10, metadata=meta('Narrowest worker on the median ring across the line of '
                                    'sight (a post with a rope tied to it is narrower).',
                                    min=0.0, max=2.0))
    worker_max_volume_m3: float = field(
        default=2.5, metadata=meta('Largest occupied-voxel volume of a worker.', min=0.01,
                                   max=50.0))
    worker_max_bottom_m: float = field(
        default=1.2, metadata=meta('A worker stands on the ground: the lowest point is at '
                                   'most this above it (occlusion allowance).', min=0.0,
                                   max=5.0))
    worker_min_density: float = field(
        default=0.15, metadata=meta('Fewest points, as a fraction of those a standing person '
                                    'returns at that range.', min=0.0, max=1.0))
    confident_height_m: float = field(
        default=1.2, metadata=meta('A worker at least this tall (on two rings or more) is '
                                   'a confident one: never learned into the static map (static '
                                   'only when mostly in learned background where no confident '
                                   'worker stood); lower ones (a cone or a crouching person) '
                                   'are weak.', min=0.1, max=3.0))
    vehicle_min_length_m: float = field(
        default=2.5, metadata=meta('Shortest longest-side of a vehicle.', min=0.5, max=30.0))
    vehicle_min_height_m: float = field(
        default=1.0, metadata=meta('Lowest vehicle.', min=0.1, max=10.0))
    max_classify_range_m: float = field(
        default=40.0, metadata=meta('Farther candidates are unknown (too sparse to tell).',
                                    min=1.0, max=300.0))

    def __post_init__(self) -> None:
        validate(self)
        if self.worker_max_height_m <= self.worker_min_height_m:
            raise ConfigError('worker_max_height_m: must be greater than worker_min_height_m')


@dataclass(frozen=True)
class MachineConfig:
    """The scanner on the machine: the closest candidate in the arm's reach is the bucket."""

    on_machine: bool = field(
        default=False, metadata=meta('The scanner is mounted on the excavator (bucket rule).'))
    arm_azimuth_deg: float = field(
        default=0.0, metadata=meta('Direction of the arm in the sensor frame.', min=-180.0,
                                   max=180.0))
    arm_half_width_deg: float = field(
        default=35.0, metadata=meta('Half-width of the sector the bucket moves in.', min=1.0,
                                    max=180.0))
    reach_min_m: float = field(
        default=1.5, metadata=meta('Closest the bucket comes to the sensor (horizontal).',
                                   min=0.0, max=50.0))
    reach_max_m: float = field(
        default=10.0, metadata=meta('The machine\'s reach from the sensor (horizontal).',
                                    min=0.5, max=50.0))
    front_offset_m: float = field(
        default=0.0, metadata=meta('Sideways offset (left +) of the boom\'s vertical plane '
                                   'from the sensor, in the sensor frame.', min=-10.0,
                                   max=10.0))
    front_half_width_m: float = field(
        default=0.0, metadata=meta('Half-width of the corridor round the boom plane that '
                                   'holds the front (boom, arm, bucket), e.g. 0.6; 0 (default, '
                                   'the split is not yet accurate enough): the front is not '
                                   'split and the closest candidate in the sector is the '
                                   'bucket.', min=0.0, max=5.0))
    bucket_size_m: float = field(
        default=0.6, metadata=meta('Front points within this of the front\'s far end are '
                                   'the bucket.', min=0.2, max=5.0))

    def __post_init__(self) -> None:
        validate(self)
        if self.reach_max_m <= self.reach_min_m:
            raise ConfigError('reach_max_m: must be greater than reach_min_m')


@dataclass(frozen=True)
class BackgroundConfig:
    """Static versus moving: background (fixed) or odometry-aligned static map (moving)."""

    mode: str = field(
        default='fixed', metadata=meta('fixed: the scanner stands still (odom == velodyne); '
                                       'odometry: align with the odometry pose; off: every '
                                       'candidate is moving.',
                                       choices=('fixed', 'odometry', 'off')))
    voxel_size_m: float = field(
        default=0.4, metadata=meta('Edge of the static-map voxels.', min=0.05, max=5.0))
    extent_m: float = field(
        default=120.0, metadata=meta('Side of the square static map around the start.',
                                     min=5.0, max=2000.0))
    height_m: float = field(
        default=16.0, metadata=meta('Vertical extent of the static map (centred on the '
                                    'sensor).', min=1.0, max=200.0))
    time_constant_s: float = field(
        default=20.0, metadata=meta('Occupancy memory of the static map.', min=0.5,
                                    max=3600.0))
    static_after_s: float = field(
        default=5.0, metadata=meta('Occupied this long (continuously) makes a voxel static.',
                                   min=0.1, max=3600.0))
    agent_memory_s: float = field(
        default=300.0, metadata=meta('A weak worker candidate (low, or on one ring) where a '
                                     'confident worker stood within this long never '
                                     'becomes static.', min=0.0, max=86400.0))
    max_gap_s: float = field(
        default=2.0, metadata=meta('A voxel occupied in two revolutions at most this far apart '
                                   '(revolutions dropped between) counts as occupied all '
                                   'along.', min=0.1, max=60.0))
    static_fraction: float = field(
        default=0.6, metadata=meta('A candidate is static when this fraction of its voxels '
                                   'is.', min=0.05, max=1.0))
    line_memory_s: float = field(
        default=300.0, metadata=meta('Thin-object map: how long a one-ring hit (a rope, a '
                                     'rail, a post top) is remembered.', min=0.0,
                                     max=86400.0))
    line_min_arm_m: float = field(
        default=1.2, metadata=meta('A one-ring weak candidate is static when remembered thin '
                                   'hits continue its line at least this far beyond it (a '
                                   'rope seen at moving points from a swinging scanner).',
                                   min=0.1, max=10.0))
    line_max_offset_m: float = field(
        default=0.3, metadata=meta('Largest rms distance of those hits from the line.',
                                   min=0.02, max=2.0))

    def __post_init__(self) -> None:
        validate(self)
        if self.static_after_s >= 3.0 * self.time_constant_s:
            raise ConfigError('static_after_s: must be well below 3 x time_constant_s')


@dataclass(frozen=True)
class ExtractionConfig:
    """Everything the extraction of one revolution needs."""

    range_image: RangeImageConfig = field(default_factory=RangeImageConfig)
    ground: GroundConfig = field(default_factory=GroundConfig)
    clustering: ClusteringConfig = field(default_factory=ClusteringConfig)
    classify: ClassifyConfig = field(default_factory=ClassifyConfig)
    machine: MachineConfig = field(default_factory=MachineConfig)
    background: BackgroundConfig = field(default_factory=BackgroundConfig)

    def __post_init__(self) -> None:
        validate(self)
