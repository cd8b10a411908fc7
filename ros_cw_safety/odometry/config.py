"""Configuration of the LiDAR odometry (KISS-ICP; field names follow KISS-ICP's schema)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ros_cw_safety.config import meta, validate
from ros_cw_safety.errors import ConfigError


@dataclass(frozen=True)
class OdometryConfig:
    """KISS-ICP settings plus the health checks and the moving-object exclusion."""

    max_range_m: float = field(default=100.0, metadata=meta(
        'Points farther than this are not registered (KISS-ICP data.max_range), m.', min=1.0))
    min_range_m: float = field(default=2.0, metadata=meta(
        'Points nearer than this (the machine itself) are not registered, m.', min=0.0))
    deskew: bool = field(default=True, metadata=meta(
        'Motion-compensate each revolution with the per-point time field.'))
    voxel_size_m: float = field(default=0.6, metadata=meta(
        'Local map voxel size (KISS-ICP mapping.voxel_size), m. 0.6 measured best on the '
        'simulated sites (bench/bench_odometry_sim.py: over backhoe_swing\'s 760 deg of dig '
        'cycles the yaw error ends within 0.6 deg, 0.9-1.5 deg with 0.75; 1.0 lags a 360 deg '
        'swing by 1.5 deg; 0.5 costs 1.5-2x the time of 0.75).', min=0.05))
    max_points_per_voxel: int = field(default=20, metadata=meta(
        'Points kept per map voxel (KISS-ICP: 20). With the ground constraint, 20 follows '
        'swings best (bench_odometry_sim.py backhoe_swing: p95 yaw error 0.60 deg, 1.6 deg '
        'with 2); without it, 2 (20: travel drift 11 %).', min=1, max=1000))
    initial_threshold_m: float = field(default=2.0, metadata=meta(
        'Initial correspondence threshold of the adaptive threshold, m.', min=0.01))
    min_motion_m: float = field(default=0.1, metadata=meta(
        'Motion below which the adaptive threshold is not updated, m.', min=0.0))
    max_num_iterations: int = field(default=500, metadata=meta(
        'ICP iteration limit.', min=1))
    convergence_criterion: float = field(default=1e-4, metadata=meta(
        'ICP convergence on the update norm.', min=1e-9))
    max_num_threads: int = field(default=0, metadata=meta(
        'Registration threads; 0 = all cores.', min=0, max=256))
    min_points_used: int = field(default=100, metadata=meta(
        'Fewest downsampled points a revolution must give to be registered.', min=3))
    max_correction_m: float = field(default=1.5, metadata=meta(
        'A registration that moves the pose more than this from the constant-velocity '
        'prediction has failed (reset), m.', min=0.01))
    max_correction_deg: float = field(default=15.0, metadata=meta(
        'Rotation limit of the same check, deg.', min=0.01, max=180.0))
    degeneracy_check: bool = field(default=True, metadata=meta(
        'Estimate point-to-plane observability of each revolution (costs ~0.5-1 ms).'))
    degenerate_eigen_ratio: float = field(default=0.01, metadata=meta(
        'A revolution whose weakest normalised translation or rotation constraint is below '
        'this is flagged degenerate.', min=0.0, max=0.34))
    position_std_m: float = field(default=0.03, metadata=meta(
        'Position standard deviation reported in the covariance of a good registration, m.',
        min=1e-4))
    rotation_std_deg: float = field(default=0.2, metadata=meta(
        'Rotation standard deviation of a good registration, deg.', min=1e-4))
    degraded_std_factor: float = field(default=30.0, metadata=meta(
        'Covariance std multiplier of a degenerate or reset revolution.', min=1.0))
    ground_thinning: bool = field(default=True, metadata=meta(
        'Register only every ground_keep_every-th ground point: KISS-ICP is point-to-point, and '
        'the dense ground rings of a level scanner move with it, so they pin the registration '
        'at the prediction (a 24 m drive followed by 0 m, a swing under-corrected).'))
    ground_keep_every: int = field(default=0, metadata=meta(
        'One of this many ground-like source points is kept; 0: none, the ground constraint '
        'gives z, roll and pitch (bench_odometry_sim.py odometry_travel_site: with 20 kept the '
        'travel lags ~0.12 m).', min=0, max=1000))
    ground_cell_m: float = field(default=1.0, metadata=meta(
        'Horizontal cell of the ground-like test: a cell whose points span less than '
        'ground_band_m in height is bare ground, m.', min=0.1))
    ground_band_m: float = field(default=0.25, metadata=meta(
        'Height span of a bare-ground cell, m.', min=0.01))
    ground_feet: bool = field(default=True, metadata=meta(
        'Also leave out of the ICP source the ground at the foot of objects (a cell that spans '
        'more than ground_band_m, level with a bare-ground neighbour: its lowest '
        'ground_band_m): those rings move with the scanner and pinned travel at the '
        'prediction (bench_odometry_sim.py odometry_travel_site).'))
    ground_constraint: bool = field(default=True, metadata=meta(
        'Correct z, roll and pitch of each registration against a height map of the ground '
        '(LeGO-LOAM-style two-step; KISS-ICP keeps x, y, yaw): with the ground thinned, '
        'point-to-point ICP lets pitch drift on travel (bench_odometry_sim.py '
        'odometry_travel_site).'))
    ground_max_residual_m: float = field(default=0.3, metadata=meta(
        'Ground points farther than this from the height map are not used in the '
        'correction (dug or filled ground, a mislabelled point), m.', min=0.01))
    ground_min_points: int = field(default=30, metadata=meta(
        'Fewest ground points matched to the height map for a correction.', min=3))
    exclude_movers: bool = field(default=False, metadata=meta(
        'Remove tracked movers (workers, bucket, vehicles) from the registration input; off: '
        'KISS-ICP\'s adaptive threshold and robust kernel alone reject them. Measured with '
        'the simulator\'s labels (the best exclusion can do; bench_odometry_sim.py '
        'exclude-labels), alone / excluded: odometry_travel_site drift (seeds 0-2) '
        '0.28/0.25/0.38 % / 0.26/0.26/0.27 %, backhoe_swing final yaw -0.07 / -0.53 deg, '
        'worst 1.03 / 1.03 deg, odometry_swing360_site worst 0.74 / 0.73 deg: no consistent '
        'gain. With the tracker\'s tracks in the graph (cw-safety eval, 40 s) it fails: the '
        'parked truck and the bucket\'s cylinders take ~9000 of 13000 points, backhoe_swing '
        'yaw error median 0.16 -> 46 deg, odometry_travel_site position error max 0.09 -> '
        '19 m.'))
    mover_margin_m: float = field(default=0.3, metadata=meta(
        'Radius added around a tracked mover\'s footprint when excluding it, m.', min=0.0))
    fixed_mount: bool = field(default=False, metadata=meta(
        'The scanner stands still (on a pole or tripod at the site edge, papers\' experiment '
        '3.2): the pose is held where it was and each revolution is registered only to check '
        'it, so odom cannot wander with the map (free KISS-ICP on a still scanner random-walks '
        '~5 cm and moves the tracks with it). A registration that disagrees beyond the '
        'tolerance for fixed_mount_confirm_revolutions in a row is a bumped mount: the pose '
        'moves there (odom stays the site frame) and /diagnostics warns.'))
    fixed_mount_tolerance_m: float = field(default=0.1, metadata=meta(
        'Registration offset from the held pose still counted as noise (fixed_mount), m.',
        min=0.001))
    fixed_mount_tolerance_deg: float = field(default=0.3, metadata=meta(
        'Rotation offset still counted as noise (fixed_mount), deg.', min=0.001, max=45.0))
    fixed_mount_inlier_m: float = field(default=0.3, metadata=meta(
        'A registered point this near the map is an inlier (fixed_mount bump test), m.',
        min=0.01))
    fixed_mount_inlier_gain: float = field(default=0.1, metadata=meta(
        'A registration beyond the tolerance counts towards a bump only when it puts this '
        'much larger a share of the points on the map than the held pose does (fixed_mount).',
        min=0.0, max=1.0))
    fixed_mount_confirm_revolutions: int = field(default=5, metadata=meta(
        'Revolutions in a row beyond the tolerance before the mount counts as moved '
        '(fixed_mount; one revolution half hidden by a passing truck must not move it).',
        min=1, max=1000))

    def __post_init__(self) -> None:
        validate(self)
        if self.min_range_m >= self.max_range_m:
            raise ConfigError(
                f'min_range_m: must be < max_range_m ({self.max_range_m}), got {self.min_range_m}')
