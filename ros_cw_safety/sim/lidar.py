"""
The VLP-16 sensor model (pure numpy): firing geometry and timing, ray casting, noise.

Each firing sequence ``j`` (global index since sim time 0) fires the 16 lasers at
``j * 55.296 µs + laser * 2.304 µs``; the rotor azimuth turns at ``rpm`` (clockwise seen from
above, 0 along the sensor's +x, as the VLP-16 manual and the ROS driver define it). A laser's
beam leaves from its vertical-correction offset, so the driver's reconstruction
``distance * direction + offset`` is exact. Moving bodies are interpolated linearly between the
scene at the start and end of the cast interval (one revolution), i.e. evaluated at each
firing's own time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ros_cw_safety.sim import geometry as geo
from ros_cw_safety.sim.scenario import Scenario, SensorSpec
from ros_cw_safety.sim.scene import Body, SceneState, car_box, hall_box
from ros_cw_safety.velodyne import vlp16

NO_HIT = -2  # body index: no return
ENVIRONMENT = -1  # body index: ground, pit, walls

LASER_OMEGA = np.radians(vlp16.LASER_ELEVATION_DEG)
LASER_VC_M = vlp16.LASER_VERTICAL_CORRECTION_MM / 1000.0
DUAL_OFFSET_RAD = math.radians(0.12)  # second sample inside the beam footprint (mixed pixels)
DUAL_MIN_SEPARATION_M = 0.6


@dataclass
class Returns:
    """Per firing (n_seq, 16): range (0 = no return), reflectivity, hit body index."""

    range_m: np.ndarray
    refl: np.ndarray  # uint8
    body: np.ndarray  # int32, NO_HIT / ENVIRONMENT / index into the state's bodies


@dataclass
class Firings:
    """Timing and geometry of a run of firing sequences (arrays (n_seq, 16))."""

    seq: np.ndarray  # (n_seq,) global sequence index
    t_s: np.ndarray  # sim time of each firing
    azimuth_rad: np.ndarray  # rotor azimuth (clockwise), unwrapped
    dir_local: np.ndarray  # (n_seq, 16, 3) sensor frame
    origin_local: np.ndarray  # (n_seq, 16, 3) sensor frame


class Vlp16Model:
    """Firing pattern of one VLP-16 at ``spec.rpm``."""

    def __init__(self, spec: SensorSpec) -> None:
        self.spec = spec
        self.omega_rad_s = 2 * math.pi * spec.rpm / 60.0
        self.rev_s = 60.0 / spec.rpm

    def revolution_sequences(self, n: int) -> tuple[int, int]:
        """Global sequence range [j0, j1) of revolution ``n`` (rotor azimuth in [0, 360°))."""
        dt = vlp16.FIRING_SEQUENCE_S
        return (math.ceil(n * self.rev_s / dt - 1e-9),
                math.ceil((n + 1) * self.rev_s / dt - 1e-9))

    def firings(self, j0: int, j1: int, az_offset_rad: float = 0.0) -> Firings:
        """Geometry of sequences [j0, j1)."""
        seq = np.arange(j0, j1)
        t = seq[:, None] * vlp16.FIRING_SEQUENCE_S + vlp16.LASER_FIRING_OFFSET_S[None, :]
        az = self.omega_rad_s * t + az_offset_rad
        ca, sa = np.cos(az), np.sin(az)
        cw, sw = np.cos(LASER_OMEGA), np.sin(LASER_OMEGA)
        d = np.stack([cw * ca, -cw * sa, np.broadcast_to(sw, ca.shape)], axis=-1)
        o = LASER_VC_M[None, :, None] * np.stack(
            [-sw * ca, sw * sa, np.broadcast_to(cw, ca.shape)], axis=-1)
        return Firings(seq, t, az, d, o)


def _interp_pose(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    dyaw = (b[3] - a[3] + math.pi) % (2 * math.pi) - math.pi
    out = a[None, :] + u[:, None] * (b - a)[None, :]
    out[:, 3] = a[3] + u * dyaw
    return out


def _to_site(f: Firings, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rays (N, 3) origins and directions in the site frame (pose (N, 4) per ray)."""
    c, s = np.cos(pose[:, 3]), np.sin(pose[:, 3])
    d = f.dir_local.reshape(-1, 3)
    o = f.origin_local.reshape(-1, 3)
    dw = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    ow = np.stack([pose[:, 0] + c * o[:, 0] - s * o[:, 1], pose[:, 1] + s * o[:, 0] + c * o[:, 1],
                   pose[:, 2] + o[:, 2]], axis=1)
    return ow, dw


class RayCaster:
    """Casts a run of firings against the scene between two instants."""

    def __init__(self, scenario: Scenario) -> None:
        self.scn = scenario

    def environment(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Static surroundings: ground (with the pit) or the hall (walls, doorways, cars)."""
        g = self.scn.ground
        refl = np.full(len(o), g.reflectivity)
        t = geo.ray_plane(o, d, g.z0, g.slope_x, g.slope_y)
        pit = self.scn.pit
        if pit is not None:
            hit = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
            inside = np.isfinite(t) & pit.contains_xy(hit[:, 0], hit[:, 1])
            if inside.any():
                top = float(g.height(pit.x, pit.y))
                centre = np.array([pit.x, pit.y, top - pit.depth / 2 + 0.25])
                half = np.array([pit.size_x / 2, pit.size_y / 2, pit.depth / 2 + 0.25])
                t_in = geo.ray_box_exit(o[inside], d[inside], centre, half, pit.yaw)
                t[inside] = t_in
                refl[inside] = g.reflectivity * 0.8  # fresh soil, darker
        hall = self.scn.hall
        if hall is not None:
            centre, half = hall_box(hall)
            t_wall = geo.ray_box_exit(o, d, centre, half, 0.0)
            closer = t_wall < t
            t = np.where(closer, t_wall, t)
            refl = np.where(closer, 60.0, refl)
            for e in self.scn.elevators:
                hit = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
                from ros_cw_safety.sim.scenario import elevator_doorway
                door = elevator_doorway(hall, e)
                through = np.isfinite(t) & door.contains_xy(hit[:, 0], hit[:, 1]) & (
                    hit[:, 2] < 2.1)
                if through.any():
                    cc, ch, cyaw = car_box(hall, e)
                    t[through] = geo.ray_box_exit(o[through], d[through], cc, ch, cyaw)
                    refl[through] = 80.0
        return t, refl

    def cast(self, f: Firings, a: SceneState, b: SceneState,
             sensor_pose_a: np.ndarray, sensor_pose_b: np.ndarray) -> tuple[np.ndarray, ...]:
        """
        (t, refl, body) per ray (N,) for firings ``f`` between states ``a`` and ``b``.

        Also returns the per-ray sensor pose (N, 4) and ray origins/directions.
        """
        n_seq = len(f.seq)
        span = max(b.t_s - a.t_s, 1e-9)
        u = ((f.t_s.reshape(-1) - a.t_s) / span)
        pose = _interp_pose(sensor_pose_a, sensor_pose_b, u)
        o, d = _to_site(f, pose)
        t, refl = self.environment(o, d)
        body = np.where(np.isfinite(t), ENVIRONMENT, NO_HIT).astype(np.int32)
        # column direction in the site frame (first laser of each sequence) for culling
        col_pose = pose.reshape(n_seq, 16, 4)[:, 0, :]
        col_az = col_pose[:, 3] - f.azimuth_rad[:, 0]
        smid = 0.5 * (sensor_pose_a[:3] + sensor_pose_b[:3])
        smove = float(np.linalg.norm(sensor_pose_b[:2] - sensor_pose_a[:2]))
        tan_w = np.tan(LASER_OMEGA)
        for i, (ba, bb) in enumerate(zip(a.bodies, b.bodies, strict=True)):
            if not (ba.present or bb.present):
                continue
            if not ba.present:
                ba = bb
            if not bb.present:
                bb = ba
            ca, ra = ba.bounding_sphere()
            cb, rb = bb.bounding_sphere()
            centre = 0.5 * (ca + cb)
            radius = max(ra, rb) + 0.5 * float(np.linalg.norm(cb - ca)) + smove + 0.05
            rho = math.hypot(centre[0] - smid[0], centre[1] - smid[1])
            # lasers whose beam can reach the body's height band within its horizontal range
            z_lo = min(ba.z_range()[0], bb.z_range()[0])
            z_hi = max(ba.z_range()[1], bb.z_range()[1])
            h0, h1 = max(0.0, rho - radius), rho + radius
            za, zb = smid[2] + h0 * tan_w, smid[2] + h1 * tan_w
            reach = (np.maximum(za, zb) + 0.05 >= z_lo) & (np.minimum(za, zb) - 0.05 <= z_hi)
            lasers = np.flatnonzero(reach)
            if len(lasers) == 0:
                continue
            if rho <= radius + 0.3:
                cols = np.arange(n_seq)
            else:
                half = math.asin(min(1.0, radius / rho)) + math.radians(1.0)
                bearing = math.atan2(centre[1] - smid[1], centre[0] - smid[0])
                dd = (col_az - bearing + math.pi) % (2 * math.pi) - math.pi
                cols = np.flatnonzero(np.abs(dd) <= half)
                if len(cols) == 0:
                    continue
            idx = (cols[:, None] * 16 + lasers[None, :]).reshape(-1)
            oo, dv, uu = o[idx], d[idx], u[idx]
            same = ba is bb or _same_pose(ba, bb)
            tb = np.full(len(idx), np.inf)
            rb_ = np.zeros(len(idx))
            if len(ba.cap_r):
                if same:
                    p0, p1 = ba.cap_p0, ba.cap_p1
                else:
                    w = uu[:, None, None]
                    p0 = ba.cap_p0 + w * (bb.cap_p0 - ba.cap_p0)
                    p1 = ba.cap_p1 + w * (bb.cap_p1 - ba.cap_p1)
                tc = geo.ray_capsules(oo, dv, p0, p1, ba.cap_r)
                k = np.argmin(tc, axis=1)
                tb = tc[np.arange(len(idx)), k]
                rb_ = ba.cap_refl[k]
            if len(ba.box_h):
                if same:
                    bc, yaw = ba.box_c, ba.box_yaw
                else:
                    bc = ba.box_c + uu[:, None, None] * (bb.box_c - ba.box_c)
                    dy = (bb.box_yaw - ba.box_yaw + math.pi) % (2 * math.pi) - math.pi
                    yaw = ba.box_yaw + uu[:, None] * dy
                tx = geo.ray_boxes(oo, dv, bc, ba.box_h, yaw)
                k = np.argmin(tx, axis=1)
                tbx = tx[np.arange(len(idx)), k]
                better = tbx < tb
                tb = np.where(better, tbx, tb)
                rb_ = np.where(better, ba.box_refl[k], rb_)
            closer = tb < t[idx]
            if closer.any():
                sel = idx[closer]
                t[sel] = tb[closer]
                refl[sel] = rb_[closer]
                body[sel] = i
        return t, refl, body, pose, o, d


def _same_pose(a: Body, b: Body) -> bool:
    return (a.cap_p0.shape == b.cap_p0.shape and np.array_equal(a.cap_p0, b.cap_p0)
            and np.array_equal(a.cap_p1, b.cap_p1) and np.array_equal(a.box_c, b.box_c)
            and np.array_equal(a.box_yaw, b.box_yaw))


def sensor_effects(t: np.ndarray, refl: np.ndarray, body: np.ndarray, o: np.ndarray,
                   d: np.ndarray, spec: SensorSpec,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Range noise, reflectivity-limited max range, missed returns -> (range_m, refl u8, body)."""
    n = len(t)
    r = t + rng.normal(0.0, spec.range_noise_m, n) if spec.range_noise_m > 0 else t.copy()
    # dark surfaces are lost earlier: range limit scales with sqrt(reflectivity / 60)
    limit = spec.max_range_m * np.clip(np.sqrt(refl / 60.0), 0.3, 1.0)
    ok = np.isfinite(t) & (r <= limit) & (r >= vlp16.MIN_RANGE_M)
    ok &= rng.random(n) >= spec.miss_probability
    # grazing incidence on the ground returns less
    inten = refl * (0.75 + 0.25 * np.abs(d[:, 2])) + rng.normal(0.0, 2.0, n)
    inten = np.clip(np.rint(inten), 1, 255).astype(np.uint8)
    r = np.where(ok, r, 0.0)
    return r, np.where(ok, inten, 0).astype(np.uint8), np.where(ok, body, NO_HIT).astype(np.int32)
