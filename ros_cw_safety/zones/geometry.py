"""
Zone geometry (shapely, pure): zones, the machine pose, the swept motion area.

Zones lie in ``odom`` or relative to the machine; the motion area is the region swept by the
bucket, arm and upper structure over the recent past.

Frames: ``odom`` is the site frame (KISS-ICP's first pose); ``base_link`` is the machine's
upper structure: origin at the swing centre, x along the arm, z up. A zone given in
``base_link`` swings with the machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from ros_cw_safety.contract import FRAME_BASE, FRAME_ODOM
from ros_cw_safety.zones.config import MachineConfig, MotionAreaConfig
from shapely import affinity
from shapely.geometry import LineString, MultiPolygon, Point, Polygon
from shapely.geometry.base import BaseGeometry

ZONE_FRAMES = (FRAME_ODOM, FRAME_BASE)
SOURCE_CONFIGURED = 'configured'
SOURCE_MOTION_AREA = 'motion_area'
SOURCE_PIT = 'pit'
MOTION_AREA_NAME = 'motion_area'
_QUAD_SEGS = 4  # arcs of buffers: 16 segments per circle is plenty at fence scale


@dataclass(frozen=True)
class MachinePose:
    """Swing centre (odom, m) and heading of the upper structure (rad, odom)."""

    x_m: float
    y_m: float
    yaw_rad: float

    def to_odom(self, geom: BaseGeometry) -> BaseGeometry:
        """A geometry given in ``base_link`` moved into ``odom``."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return affinity.affine_transform(geom, [c, -s, s, c, self.x_m, self.y_m])

    def heading_point(self, distance_m: float) -> tuple[float, float]:
        """The point ``distance_m`` ahead of the swing centre along the arm (odom)."""
        return (self.x_m + distance_m * math.cos(self.yaw_rad),
                self.y_m + distance_m * math.sin(self.yaw_rad))


def machine_pose_from_sensor(
    sensor_x_m: float, sensor_y_m: float, sensor_yaw_rad: float, cfg: MachineConfig
) -> MachinePose:
    """Swing centre and heading from the sensor pose in odom and the sensor's mounting offset."""
    heading = sensor_yaw_rad - cfg.sensor_yaw_offset_rad
    c, s = math.cos(heading), math.sin(heading)
    ox, oy = cfg.sensor_offset_x_m, cfg.sensor_offset_y_m
    return MachinePose(sensor_x_m - (c * ox - s * oy), sensor_y_m - (s * ox + c * oy), heading)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z) of a unit quaternion."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True)
class Zone:
    """
    One fence: a polygon with a category of the space subdivision and the level it raises.

    ``alert_level`` is the level an agent inside gets (CLEAR for a safe outdoor area);
    the motion area's levels follow the machine's state instead (see alerts.py).
    """

    name: str
    category: str  # contract.ZONE_CATEGORIES
    alert_level: str  # CLEAR | CAUTION | DANGER
    polygon: Polygon  # in frame_id
    frame_id: str = FRAME_ODOM
    source: str = SOURCE_CONFIGURED

    def in_odom(self, pose: MachinePose | None) -> Polygon | None:
        """The polygon in odom (None for a machine-relative zone while the pose is unknown)."""
        if self.frame_id == FRAME_ODOM:
            return self.polygon
        if pose is None:
            return None
        return pose.to_odom(self.polygon)


def _circle(x: float, y: float, r: float, n: int = 16) -> np.ndarray:
    a = np.linspace(0.0, math.tau, n, endpoint=False)
    # Vertices on a slightly larger circle so the polygon contains the true disc.
    r = r / math.cos(math.pi / n)
    return np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])


def footprint_points(
    pose: MachinePose, bucket_xy: tuple[float, float] | None, cfg: MachineConfig,
    margin_m: float = 0.0,
) -> np.ndarray:
    """
    (K, 2) odom points whose convex hull holds the machine at one instant, plus ``margin_m``.

    Upper structure, tail swing disc, and the arm from the swing centre to the bucket (full
    reach along the heading when no bucket is known: fail safe). Convex hulls of point sets
    are much cheaper than unions, and the hull only adds the space between arm and body, which
    the machine sweeps anyway.
    """
    half_l, half_w = cfg.body_length_m / 2.0 + margin_m, cfg.body_width_m / 2.0 + margin_m
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    corners = np.array([[-half_l, -half_w], [half_l, -half_w], [half_l, half_w],
                        [-half_l, half_w]])
    body = corners @ np.array([[c, s], [-s, c]]) + (pose.x_m, pose.y_m)
    parts = [body]
    if cfg.tail_swing_radius_m > 0.0:
        parts.append(_circle(pose.x_m, pose.y_m, cfg.tail_swing_radius_m + margin_m))
    # max_reach_m is the bucket tip's reach (the spec sheet's), so the assumed bucket centre
    # lies half a bucket inside it.
    tip = bucket_xy if bucket_xy is not None else pose.heading_point(
        max(cfg.max_reach_m - cfg.arm_width_m / 2.0, 0.0))
    parts.append(_circle(tip[0], tip[1], cfg.arm_width_m / 2.0 + margin_m, 8))
    return np.vstack(parts)


def _hull(points: np.ndarray) -> Polygon:
    return shapely.multipoints(points).convex_hull



@dataclass
class _Chunk:
    start_ns: int
    end_ns: int
    geoms: list[BaseGeometry] = field(default_factory=list)
    union: BaseGeometry | None = None


class SweptArea:
    """
    The machine's motion area: the region swept over the last ``history_s`` plus a margin.

    Poses enter as keyframes (when the swing, bucket or machine moved enough, or after a
    period); the region between consecutive keyframes is their convex hull, which covers the
    sector swept by the arm between them. Hulls are unioned per time chunk, so one revolution
    costs a union of three polygons and an expired chunk simply drops out.
    """

    def __init__(self, machine: MachineConfig, cfg: MotionAreaConfig) -> None:
        self.machine = machine
        self.cfg = cfg
        self._chunks: list[_Chunk] = []
        self._closed_union: BaseGeometry | None = None
        self._last_key: tuple[int, MachinePose, tuple[float, float] | None, Polygon] | None = None
        self._live: BaseGeometry | None = None
        self._area: Polygon | None = None
        self._reaches: list[tuple[int, float]] = []  # (stamp_ns, bucket reach) of keyframes
        self._pose: MachinePose | None = None

    @property
    def reach_m(self) -> float:
        """
        Largest bucket tip reach over the history (max_reach_m when no bucket was seen).

        The tip lies half a bucket beyond the bucket track's centre; the machine cannot reach
        further than max_reach_m, so a farther "bucket" (a misdetection) does not grow it.
        """
        half = self.machine.arm_width_m / 2.0
        seen = max((r + half for _, r in self._reaches), default=self.machine.max_reach_m)
        return min(seen, self.machine.max_reach_m)

    @property
    def polygon(self) -> Polygon | None:
        """The motion area in odom (None before the first pose)."""
        return self._area

    def update(
        self, stamp_ns: int, pose: MachinePose, bucket_xy: tuple[float, float] | None
    ) -> Polygon:
        """Add the machine state of one revolution; returns the motion area."""
        pts = footprint_points(pose, bucket_xy, self.machine, self.cfg.margin_m)
        chunk_ns = int(self.cfg.chunk_s * 1e9)
        closed_changed = self._expire(stamp_ns)
        horizon = stamp_ns - int(self.cfg.history_s * 1e9)
        reach_before = self.reach_m
        self._reaches = [(t, r) for t, r in self._reaches if t >= horizon]
        if bucket_xy is not None:
            self._reaches.append((stamp_ns, math.hypot(bucket_xy[0] - pose.x_m,
                                                       bucket_xy[1] - pose.y_m)))
        keyframe = True
        if self._last_key is None:
            foot = _hull(pts)
            self._add_geom(stamp_ns, foot, chunk_ns)
            self._last_key = (stamp_ns, pose, bucket_xy, pts)
            self._live = foot
        else:
            last_ns, last_pose, last_bucket, last_pts = self._last_key
            # The hull of two consecutive footprints covers the sector swept between them.
            hull = _hull(np.vstack([last_pts, pts]))
            keyframe = self._is_keyframe(stamp_ns, pose, bucket_xy, last_ns, last_pose,
                                         last_bucket)
            if keyframe:
                closed_changed |= self._add_geom(stamp_ns, hull, chunk_ns)
                self._last_key = (stamp_ns, pose, bucket_xy, pts)
                self._live = _hull(pts)
            else:
                self._live = hull
        if (not keyframe and not closed_changed and self._area is not None
                and math.isclose(self.reach_m, reach_before) and self._pose == pose
                and self._live.within(self._area)):
            return self._area  # nothing new was swept: skip the unions
        self._pose = pose
        if closed_changed:
            closed = [c.union for c in self._chunks[:-1] if c.union is not None]
            self._closed_union = shapely.union_all(closed) if closed else None
        open_chunk = self._chunks[-1]
        if open_chunk.union is None:
            open_chunk.union = shapely.union_all(open_chunk.geoms)
        parts = [open_chunk.union, self._live]
        if self._closed_union is not None:
            parts.append(self._closed_union)
        if self.cfg.swing_circle:
            reach = self.machine.max_reach_m if self.cfg.swing_circle_full_reach else self.reach_m
            radius = reach + self.cfg.margin_m
            parts.append(shapely.Polygon(_circle(pose.x_m, pose.y_m, radius, 32)))
        swept = shapely.union_all(parts)
        if self.cfg.simplify_m > 0.0:
            swept = swept.simplify(self.cfg.simplify_m)
        self._area = _largest_polygonal(swept)
        return self._area

    def _is_keyframe(self, stamp_ns: int, pose: MachinePose, bucket, last_ns: int,
                     last_pose: MachinePose, last_bucket) -> bool:
        cfg = self.cfg
        if (stamp_ns - last_ns) * 1e-9 >= cfg.keyframe_period_s:
            return True
        dyaw = abs(math.remainder(pose.yaw_rad - last_pose.yaw_rad, math.tau))
        if dyaw >= cfg.keyframe_yaw_rad:
            return True
        if math.hypot(pose.x_m - last_pose.x_m, pose.y_m - last_pose.y_m) >= cfg.keyframe_move_m:
            return True
        if (bucket is None) != (last_bucket is None):
            return True
        return bucket is not None and math.dist(bucket, last_bucket) >= cfg.keyframe_move_m

    def _add_geom(self, stamp_ns: int, geom: BaseGeometry, chunk_ns: int) -> bool:
        """Append to the open chunk; returns True when a chunk was closed."""
        closed = False
        if not self._chunks or stamp_ns >= self._chunks[-1].start_ns + chunk_ns:
            closed = bool(self._chunks)
            if self._chunks and self._chunks[-1].union is None:
                self._chunks[-1].union = shapely.union_all(self._chunks[-1].geoms)
            self._chunks.append(_Chunk(stamp_ns, stamp_ns))
        chunk = self._chunks[-1]
        chunk.geoms.append(geom)
        chunk.end_ns = stamp_ns
        chunk.union = geom if chunk.union is None else shapely.union_all([chunk.union, geom])
        return closed

    def _expire(self, stamp_ns: int) -> bool:
        horizon = stamp_ns - int(self.cfg.history_s * 1e9)
        n = 0
        # The open (last) chunk never expires: it holds the current pose.
        while n < len(self._chunks) - 1 and self._chunks[n].end_ns < horizon:
            n += 1
        if n:
            del self._chunks[:n]
        return n > 0


def _largest_polygonal(geom: BaseGeometry) -> Polygon | MultiPolygon:
    """The polygonal part of a union result (pieces apart after travel stay apart)."""
    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    polys = [g for g in getattr(geom, 'geoms', []) if isinstance(g, Polygon)]
    if not polys:
        return Polygon()
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)


def time_to_entry_s(
    area: Polygon, x_m: float, y_m: float, vx_mps: float, vy_mps: float, horizon_s: float,
    min_speed_mps: float,
) -> float:
    """
    Seconds until a straight walk at (vx, vy) enters ``area``; inf if not within the horizon.

    0 when already inside.
    """
    p = Point(x_m, y_m)
    if area.is_empty:
        return math.inf
    if area.contains(p):
        return 0.0
    speed = math.hypot(vx_mps, vy_mps)
    if speed < max(min_speed_mps, 1e-6) or horizon_s <= 0.0:
        return math.inf
    ray = LineString([(x_m, y_m), (x_m + vx_mps * horizon_s, y_m + vy_mps * horizon_s)])
    hit = ray.intersection(area)
    if hit.is_empty:
        return math.inf
    return p.distance(hit) / speed


def polygon_rings(geom: BaseGeometry) -> list[list[list[float]]]:
    """Exterior rings of a (multi)polygon as [[[x, y], ...], ...] (closed)."""
    if geom is None or geom.is_empty:
        return []
    polys = geom.geoms if hasattr(geom, 'geoms') else [geom]
    return [[[round(x, 3), round(y, 3)] for x, y in p.exterior.coords]
            for p in polys if isinstance(p, Polygon)]
