"""
LiDAR odometry of the scanner on the swinging machine: KISS-ICP with health checks (pure).

KISS-ICP's own ``KissICP.register_frame`` commits every result to its map. This wrapper runs the
same steps (deskew, voxelize, adaptive threshold, ICP against the local map) from the package's
components, but checks the result before committing it::

    deskew the revolution with the per-point time field (to its last point)
    optionally drop points on tracked movers (predicted into this revolution)
    too few points left            -> hold the pose, flag, do not touch the map
    ICP from the constant-velocity prediction
    (optionally deskew again with the motion ICP found, and register again)
    non-finite or implausible jump -> failed: reset the map at the prediction (odom continues)
    z, roll, pitch from the ground height map (ground.py); x, y, yaw stay ICP's
    point-to-plane observability   -> degenerate flag (inflated covariance)
    commit: threshold, map, velocity

Poses are 4x4 float64, odom <- velodyne. ``odom`` is the sensor pose at the first revolution's
stamp (its first point): the first result is identity. KISS-ICP deskews to the revolution's
last point and its map frame is the sensor at the end of the first revolution; the wrapper moves
every reported pose back to its revolution's first point along the constant-velocity motion, and
from the map frame into odom with the motion during the first revolution (estimated from the
second registration's velocity; exact for a still scanner or a constant swing).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from kiss_icp.mapping import VoxelHashMap
from kiss_icp.preprocess import Preprocessor
from kiss_icp.registration import Registration
from kiss_icp.threshold import AdaptiveThreshold
from kiss_icp.voxelization import voxel_down_sample
from ros_cw_safety.odometry.config import OdometryConfig
from ros_cw_safety.odometry.ground import (
    GroundHeightMap,
    correction_matrix,
    ground_correction,
    ground_masks,
)
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

STATUS_OK = 'ok'
STATUS_DEGENERATE = 'degenerate'
STATUS_INSUFFICIENT = 'insufficient_points'
STATUS_RESET = 'registration_failed_reset'
STATUS_RESTARTED = 'restarted'  # time went backwards (a replay restarted): odom from identity
STATUS_MOUNT_MOVED = 'fixed_mount_moved'  # a fixed scanner was bumped: the held pose moved
STATUS_FAILED_HELD = 'registration_failed_held'  # fixed mount: implausible check, pose held

# Shortest scan span that can be deskewed: KISS-ICP normalises the times by their span, and a
# zero span aborts inside Sophus.
_MIN_DESKEW_SPAN_S = 1e-4
_NORMAL_NEIGHBOURS = 8
_DEGENERACY_SAMPLES = 256


@dataclass(frozen=True)
class OdometryResult:
    """The pose of one revolution and the health of its registration."""

    stamp_ns: int
    pose: np.ndarray  # (4, 4) odom <- velodyne at the revolution stamp (first point)
    pose_end: np.ndarray  # (4, 4) at the revolution's last point (KISS-ICP's pose)
    linear_velocity: np.ndarray  # (3,) m/s, velodyne frame
    angular_velocity: np.ndarray  # (3,) rad/s, velodyne frame
    covariance: np.ndarray  # (6, 6) x y z roll pitch yaw, m^2 / rad^2
    status: str
    registration_ms: float
    n_points_in: int
    n_points_used: int  # downsampled points ICP registered
    n_points_excluded: int  # on tracked movers
    n_points_invalid: int  # non-finite coordinates or time
    degenerate: bool
    weakest_constraint: float  # normalised smallest eigenvalue, 0..1/3
    threshold_m: float  # adaptive correspondence threshold (sigma)
    correction_m: float  # ICP correction of the prediction
    correction_deg: float
    resets: int

    @property
    def ok(self) -> bool:
        """True for a registration that was committed without a flag."""
        return self.status == STATUS_OK


@dataclass
class _Counters:
    revolutions: int = 0
    resets: int = 0
    restarts: int = 0
    insufficient: int = 0
    degenerate: int = 0
    invalid_points: int = 0
    ground_unobserved: int = 0  # registrations the ground could not correct
    mount_strikes: int = 0  # fixed mount: registrations beyond the tolerance of the held pose
    mount_moves: int = 0  # fixed mount: confirmed moves of the scanner
    last_mount_move_m: float = 0.0
    last_mount_move_deg: float = 0.0
    extra: dict[str, int] = field(default_factory=dict)


def _rotation_angle_deg(rot: np.ndarray) -> float:
    c = (np.trace(rot) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def _orthonormal(pose: np.ndarray) -> np.ndarray:
    # Sophus aborts the process on a non-orthonormal rotation: re-project before handing over.
    out = np.array(pose, dtype=float)
    u, _, vt = np.linalg.svd(out[:3, :3])
    out[:3, :3] = u @ vt
    out[3] = [0.0, 0.0, 0.0, 1.0]
    return out


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _left_jacobian(w: np.ndarray) -> np.ndarray:
    # SO(3) left Jacobian V: t = V v for the twist (w, v); series below 1e-6 rad.
    th = float(np.linalg.norm(w))
    k = _hat(w)
    if th < 1e-6:
        return np.eye(3) + 0.5 * k + k @ k / 6.0
    return (np.eye(3) + (1.0 - math.cos(th)) / th**2 * k
            + (th - math.sin(th)) / th**3 * (k @ k))


def motion_velocity(delta: np.ndarray, duration_s: float) -> np.ndarray:
    """
    Twist per second of the motion ``delta`` (4x4) over ``duration_s`` (the SE(3) logarithm).

    (6,): rotation vector, then linear velocity. A swing about a centre away from the sensor is
    one constant twist, whatever the span it is measured over.
    """
    if duration_s <= 0.0:
        return np.zeros(6)
    w = Rotation.from_matrix(delta[:3, :3]).as_rotvec()
    v = np.linalg.solve(_left_jacobian(w), delta[:3, 3])
    return np.r_[w, v] / duration_s


def velocity_motion(velocity: np.ndarray, duration_s: float) -> np.ndarray:
    """4x4 motion of a ``motion_velocity`` twist over ``duration_s`` (the SE(3) exponential)."""
    xi = np.asarray(velocity, dtype=float) * duration_s
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(xi[:3]).as_matrix()
    out[:3, 3] = _left_jacobian(xi[:3]) @ xi[3:]
    return out


def constraint_eigenvalues(points: np.ndarray,
                           max_samples: int = _DEGENERACY_SAMPLES) -> tuple[float, float]:
    """
    Normalised smallest eigenvalues of the point-to-plane information in translation and rotation.

    ``points`` (N, 3), sensor frame. Normals by PCA over the nearest neighbours; translation:
    eig(mean n n^T) (sums to 1: 1/3 each in a room, 0 along a corridor or over bare ground);
    rotation: eig(mean (p x n)(p x n)^T) / mean |p|^2 (0 about the axis nothing constrains).
    The means are over at most ``max_samples`` evenly strided points (normals from all).
    """
    n = len(points)
    if n < _NORMAL_NEIGHBOURS + 1:
        return 0.0, 0.0
    # Means over a stride of the points: the KD-tree queries and the 3x3 eigen-decompositions
    # are most of the check's cost, and a few hundred samples give the same flag.
    query = points[::max(1, -(-n // max_samples))]
    _, idx = cKDTree(points).query(query, k=_NORMAL_NEIGHBOURS)
    nbh = points[idx]
    mean = nbh.mean(axis=1)
    cov = np.matmul(nbh.transpose(0, 2, 1), nbh) - _NORMAL_NEIGHBOURS * mean[:, :, None] \
        * mean[:, None, :]
    _, vecs = np.linalg.eigh(cov)
    normals = vecs[:, :, 0]
    m = len(query)
    ht = normals.T @ normals / m
    pn = np.cross(query, normals)
    hr = pn.T @ pn / m / max(float(np.mean(np.sum(query**2, axis=1))), 1e-9)
    return float(np.linalg.eigvalsh(ht)[0]), float(np.linalg.eigvalsh(hr)[0])


def thin_ground(source: np.ndarray, ground: np.ndarray, keep_every: int) -> np.ndarray:
    """``source`` with only every ``keep_every``-th of its ``ground`` points (0: none)."""
    keep = ~ground
    if keep_every > 0:
        keep[np.flatnonzero(ground)[::keep_every]] = True
    return source[keep]


class LidarOdometry:
    """KISS-ICP odometry, one ``register`` per revolution."""

    def __init__(self, config: OdometryConfig | None = None) -> None:
        self.config = config or OdometryConfig()
        c = self.config
        self._preprocessor = Preprocessor(c.max_range_m, c.min_range_m, c.deskew,
                                          c.max_num_threads)
        self._registration = Registration(c.max_num_iterations, c.convergence_criterion,
                                          c.max_num_threads)
        self.counters = _Counters()
        self._restart()

    def _new_threshold(self) -> AdaptiveThreshold:
        c = self.config

        class _Cfg:  # the two KISS-ICP config sections AdaptiveThreshold reads
            class adaptive_threshold:  # noqa: N801
                initial_threshold = c.initial_threshold_m
                min_motion_th = c.min_motion_m

            class data:  # noqa: N801
                max_range = c.max_range_m

        return AdaptiveThreshold(_Cfg)

    def _restart(self) -> None:
        c = self.config
        self._map = VoxelHashMap(c.voxel_size_m, c.max_range_m, c.max_points_per_voxel)
        self._ground = GroundHeightMap(c.ground_cell_m)
        self._threshold = self._new_threshold()
        self._last_pose = np.eye(4)
        # Motion model: the twist per second (rotation vector, linear velocity; sensor frame)
        # between the last two committed revolutions; it deskews and predicts the next one.
        self._velocity = np.zeros(6)
        self._last_end_s: float | None = None  # last point of the last committed revolution
        self._last_ns: int | None = None
        self._last_dt_s = 0.1
        # odom <- map: KISS-ICP's map frame is the sensor at the end of the first revolution;
        # odom is the sensor at its stamp (first point). Known once the second registration
        # gives the velocity (identity for a still scanner).
        self._odom_from_map = np.eye(4)
        self._results = 0
        self._first_span_s = 0.0
        self._mount_strikes = 0  # fixed mount: registrations in a row beyond the tolerance

    def reset(self) -> None:
        """Start over: odom becomes the sensor pose at the next revolution."""
        self._restart()

    @property
    def pose_end(self) -> np.ndarray:
        """The last committed pose (last point of the last revolution), odom."""
        return self._odom_from_map @ self._last_pose

    def predicted_pose(self) -> np.ndarray:
        """Constant-velocity prediction of the next revolution's end pose, odom."""
        return self._odom_from_map @ self._last_pose @ velocity_motion(self._velocity,
                                                                       self._last_dt_s)

    def register(self, points: np.ndarray, stamp_ns: int,
                 movers_odom: np.ndarray | None = None) -> OdometryResult:
        """
        Register one revolution.

        ``points``: POINT_DTYPE array (x, y, z m and time s relative to ``stamp_ns``, velodyne
        frame). ``movers_odom``: optional (K, 3) cylinders [x_m, y_m, radius_m] in odom, the
        tracked movers predicted to this revolution; their points are not registered when the
        config's ``exclude_movers`` is set.
        """
        c = self.config
        t_start = time.perf_counter()
        stamp_ns = int(stamp_ns)
        self.counters.revolutions += 1
        restarted = self._last_ns is not None and stamp_ns <= self._last_ns
        if restarted:
            self.counters.restarts += 1
            self._restart()
        dt_s = 0.1 if self._last_ns is None else (stamp_ns - self._last_ns) * 1e-9

        xyz = np.stack([points['x'], points['y'], points['z']], axis=1).astype(np.float64)
        times = np.asarray(points['time'], dtype=np.float64)
        valid = np.isfinite(xyz).all(axis=1) & np.isfinite(times)
        n_in, n_invalid = len(xyz), int((~valid).sum())
        if n_invalid:
            self.counters.invalid_points += n_invalid
            xyz, times = xyz[valid], times[valid]
        span = float(times.max() - times.min()) if len(times) else 0.0
        stamps = times if c.deskew and span > _MIN_DESKEW_SPAN_S else np.zeros(0)
        # The revolution's last point: KISS-ICP's pose is there.
        end_s = stamp_ns * 1e-9 + (float(times.max()) if len(times) else 0.0)
        ahead_s = dt_s if self._last_end_s is None else end_s - self._last_end_s
        initial_guess = self._last_pose @ velocity_motion(self._velocity, ahead_s)  # map frame

        def prepare(delta: np.ndarray):
            # Deskew with ``delta`` (the motion over one revolution), drop tracked movers,
            # downsample: map points, ICP source (ground thinned), ground points.
            frame = self._preprocessor.preprocess(xyz, stamps, delta)
            n_excluded = 0
            if c.exclude_movers and movers_odom is not None and len(movers_odom) \
                    and len(frame):
                keep = self._outside_movers(frame, np.asarray(movers_odom, float),
                                            self._odom_from_map @ initial_guess)
                n_excluded = int((~keep).sum())
                frame = frame[keep]
            frame_down = voxel_down_sample(frame, c.voxel_size_m * 0.5) if len(frame) else frame
            source = voxel_down_sample(frame_down, c.voxel_size_m * 1.5) if len(frame) \
                else frame
            scene_points = source  # observability and the blind test: the whole revolution
            thin = c.ground_thinning and c.ground_keep_every != 1
            ground_pts = np.zeros((0, 3))
            if (thin or c.ground_constraint) and len(frame):
                g_source, g_down = ground_masks(frame, [source, frame_down], c.ground_cell_m,
                                                c.ground_band_m, [c.ground_feet, False])
                if thin:
                    source = thin_ground(source, g_source, c.ground_keep_every)
                if c.ground_constraint:
                    ground_pts = frame_down[g_down]
            return frame_down, source, scene_points, ground_pts, n_excluded

        frame_down, source, scene_points, ground_pts, n_excluded = prepare(
            velocity_motion(self._velocity, span))
        sigma = float(self._threshold.get_threshold())

        def result(status: str, pose_end: np.ndarray, degenerate: bool, weakest: float,
                   corr_m: float, corr_deg: float) -> OdometryResult:
            if self._results == 0:
                self._first_span_s = span
            elif self._results == 1:
                self._odom_from_map = velocity_motion(self._velocity, self._first_span_s)
            self._results += 1
            pose_end = self._odom_from_map @ pose_end
            pose = pose_end @ np.linalg.inv(velocity_motion(self._velocity, span))
            std_p, std_r = c.position_std_m, math.radians(c.rotation_std_deg)
            if status != STATUS_OK:
                std_p, std_r = std_p * c.degraded_std_factor, std_r * c.degraded_std_factor
            cov = np.diag([std_p**2] * 3 + [std_r**2] * 3)
            self._last_ns = stamp_ns
            if dt_s > 0:
                self._last_dt_s = dt_s
            return OdometryResult(
                stamp_ns=stamp_ns, pose=_orthonormal(pose), pose_end=pose_end.copy(),
                linear_velocity=self._velocity[3:].copy(),
                angular_velocity=self._velocity[:3].copy(),
                covariance=cov, status=status,
                registration_ms=(time.perf_counter() - t_start) * 1e3, n_points_in=n_in,
                n_points_used=len(source), n_points_excluded=n_excluded,
                n_points_invalid=n_invalid, degenerate=degenerate, weakest_constraint=weakest,
                threshold_m=sigma, correction_m=corr_m, correction_deg=corr_deg,
                resets=self.counters.resets,
            )

        if len(scene_points) < c.min_points_used:
            # Blind revolution (sensor blocked, all points filtered): nothing to register.
            # Hold the pose and the map; the velocity is kept for the next prediction.
            self.counters.insufficient += 1
            return result(STATUS_RESTARTED if restarted else STATUS_INSUFFICIENT,
                          self._last_pose, True, 0.0, 0.0, 0.0)

        new_pose = self._registration.align_points_to_map(
            points=source, voxel_map=self._map, initial_guess=initial_guess,
            max_correspondance_distance=3.0 * sigma, kernel=sigma,
        )
        new_pose = np.asarray(new_pose, dtype=float)
        if c.fixed_mount:
            status, corr_m, corr_deg = self._hold_fixed_mount(new_pose, source, frame_down,
                                                              ground_pts, end_s)
            weakest = 1.0 / 3.0
            if c.degeneracy_check:
                weakest = min(constraint_eigenvalues(scene_points))
            degenerate = weakest < c.degenerate_eigen_ratio
            if degenerate:
                self.counters.degenerate += 1
            # A weak check does not weaken the held pose: the flag is reported, the status and
            # the covariance stay those of the pose.
            if restarted:
                status = STATUS_RESTARTED
            return result(status, self._last_pose, degenerate, weakest, corr_m, corr_deg)
        deviation = np.linalg.inv(initial_guess) @ new_pose if np.isfinite(new_pose).all() \
            else np.full((4, 4), np.nan)
        corr_m = float(np.linalg.norm(deviation[:3, 3]))
        corr_deg = _rotation_angle_deg(deviation[:3, :3]) if np.isfinite(deviation).all() \
            else math.inf
        if not (np.isfinite(corr_m) and corr_m <= c.max_correction_m
                and corr_deg <= c.max_correction_deg):
            # Failed registration: restart the map at the prediction so odom continues
            # instead of drifting on a wrong match; the velocity estimate is kept.
            self.counters.resets += 1
            self._map.clear()
            self._ground.clear()
            self._threshold = self._new_threshold()
            self._map.update(frame_down, _orthonormal(initial_guess))
            self._update_ground(ground_pts, _orthonormal(initial_guess))
            self._last_pose = _orthonormal(initial_guess)  # the twist is kept
            self._last_end_s = end_s
            return result(STATUS_RESET, self._last_pose, True, 0.0,
                          corr_m if np.isfinite(corr_m) else -1.0,
                          corr_deg if np.isfinite(corr_deg) else -1.0)

        if c.ground_constraint and len(ground_pts):
            new_pose = self._ground_corrected(ground_pts, new_pose)
            deviation = np.linalg.inv(initial_guess) @ new_pose
            corr_m = float(np.linalg.norm(deviation[:3, 3]))
            corr_deg = _rotation_angle_deg(deviation[:3, :3])
        weakest = 1.0 / 3.0
        if c.degeneracy_check:
            et, er = constraint_eigenvalues(scene_points)
            weakest = min(et, er)
        degenerate = weakest < c.degenerate_eigen_ratio
        if degenerate:
            self.counters.degenerate += 1
        self._threshold.update_model_deviation(deviation)
        self._map.update(frame_down, new_pose)
        self._update_ground(ground_pts, new_pose)
        self._commit_motion(end_s, new_pose)
        if restarted:
            status = STATUS_RESTARTED
        else:
            status = STATUS_DEGENERATE if degenerate else STATUS_OK
        return result(status, new_pose, degenerate, weakest, corr_m, corr_deg)

    def _hold_fixed_mount(self, registered: np.ndarray, source: np.ndarray,
                          frame_down: np.ndarray, ground_pts: np.ndarray,
                          end_s: float) -> tuple[str, float, float]:
        # A still scanner: the held pose is the answer and the registration (from the held
        # pose, zero velocity) only checks it. The map grows at the held pose, so it cannot
        # random-walk; a registration that disagrees is left out of the map, and only a run of
        # them moves the pose (a bumped mount), where odom stays the site frame.
        c = self.config
        held = self._last_pose
        finite = bool(np.isfinite(registered).all())
        if finite and c.ground_constraint and len(ground_pts):
            registered = self._ground_corrected(ground_pts, registered)
        off_m, off_deg = -1.0, -1.0
        if finite:
            dev = np.linalg.inv(held) @ registered
            off_m = float(np.linalg.norm(dev[:3, 3]))
            off_deg = _rotation_angle_deg(dev[:3, :3])
        self._last_end_s = end_s
        if finite and off_m <= c.fixed_mount_tolerance_m \
                and off_deg <= c.fixed_mount_tolerance_deg:
            self._mount_strikes = 0
            self._map.update(frame_down, held)
            self._update_ground(ground_pts, held)
            return STATUS_OK, off_m, off_deg
        plausible = finite and off_m <= c.max_correction_m and off_deg <= c.max_correction_deg
        if plausible:
            # The swinging machine drags a registration off a still scanner by decimetres
            # (fixed_site): a bump is when the registered pose explains the scene clearly
            # better than the held one, not merely differs from it.
            held_in, reg_in = self._inlier_fractions(source, (held, registered))
            if reg_in - held_in < c.fixed_mount_inlier_gain:
                self._mount_strikes = 0
                return STATUS_OK, off_m, off_deg
        self.counters.mount_strikes += 1
        self._mount_strikes += 1
        if not plausible or self._mount_strikes < c.fixed_mount_confirm_revolutions:
            return (STATUS_OK if plausible else STATUS_FAILED_HELD), off_m, off_deg
        self._mount_strikes = 0
        self.counters.mount_moves += 1
        self.counters.last_mount_move_m, self.counters.last_mount_move_deg = off_m, off_deg
        self._last_pose = _orthonormal(registered)
        self._map.update(frame_down, self._last_pose)
        self._update_ground(ground_pts, self._last_pose)
        return STATUS_MOUNT_MOVED, off_m, off_deg

    def _inlier_fractions(self, source: np.ndarray,
                          poses: tuple[np.ndarray, ...]) -> list[float]:
        # Share of the registered points within fixed_mount_inlier_m of the map, per pose.
        r = self.config.fixed_mount_inlier_m
        map_pts = np.asarray(self._map.point_cloud())
        if not len(map_pts) or not len(source):
            return [0.0 for _ in poses]
        tree = cKDTree(map_pts)
        out = []
        for pose in poses:
            d, _ = tree.query(source @ pose[:3, :3].T + pose[:3, 3], distance_upper_bound=r)
            out.append(float(np.mean(d < r)))
        return out

    def _commit_motion(self, end_s: float, pose: np.ndarray) -> None:
        # Constant-twist model from the last two revolutions (KISS-ICP's), per second: a
        # dropped revolution scales the prediction, and the deskew takes the scan's own span.
        if self._last_end_s is not None and end_s > self._last_end_s:
            self._velocity = motion_velocity(np.linalg.inv(self._last_pose) @ pose,
                                             end_s - self._last_end_s)
        self._last_pose = pose
        self._last_end_s = end_s

    def _ground_corrected(self, ground_pts: np.ndarray, pose: np.ndarray) -> np.ndarray:
        # z, roll, pitch from the ground height map (ground.py); x, y, yaw stay KISS-ICP's.
        c = self.config
        if not len(self._ground):
            return pose
        pts = ground_pts @ pose[:3, :3].T + pose[:3, 3]
        heights, found = self._ground.lookup(pts, min_count=2)
        x = ground_correction(pts[found], pose[:3, 3], heights[found],
                              c.ground_max_residual_m, c.ground_min_points)
        if x is None:
            self.counters.ground_unobserved += 1
            return pose
        return _orthonormal(correction_matrix(x, pose[:3, 3]) @ pose)

    def _update_ground(self, ground_pts: np.ndarray, pose: np.ndarray) -> None:
        if self.config.ground_constraint and len(ground_pts):
            self._ground.update(ground_pts @ pose[:3, :3].T + pose[:3, 3], pose[:3, 3],
                                self.config.max_range_m)

    @staticmethod
    def _outside_movers(frame: np.ndarray, movers: np.ndarray, pose: np.ndarray) -> np.ndarray:
        # Movers into this revolution's (end-of-scan) sensor frame, then a vertical-cylinder
        # test per point; K is small (the tracked movers), N a revolution.
        inv = np.linalg.inv(pose)
        centres = np.c_[movers[:, :2], np.zeros(len(movers))] @ inv[:3, :3].T + inv[:3, 3]
        keep = np.ones(len(frame), dtype=bool)
        r2 = movers[:, 2] ** 2
        for k in range(len(movers)):
            d2 = (frame[:, 0] - centres[k, 0]) ** 2 + (frame[:, 1] - centres[k, 1]) ** 2
            keep &= d2 > r2[k]
        return keep
