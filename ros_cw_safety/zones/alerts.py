"""
The alert logic (pure): input staleness, machine state, per-agent alert state machine.

Hysteresis and debounce keep each agent's level steady.

Per agent and revolution two raw levels are computed: ``enter`` against the fences as drawn,
``hold`` against the fences widened by the hysteresis. A level is gained when ``enter`` reaches
it for ``enter_revolutions`` revolutions in a row, and kept while ``hold`` stays at it; a lower
level is taken only after it held for ``exit_hold_s``. So a worker standing on a line does not
make the alert flicker, and a worker stepping in is alerted on the first revolution.

Levels: DANGER inside the motion area while the machine operates, or within
``danger_radius_m`` of the bucket; CAUTION in the buffer around the motion area, heading into it
within ``caution_time_to_entry_s``, or inside it while the machine is stopped; a configured
zone raises its own ``alert_level``. FAULT is the overall level while a needed input is stale;
it is never replaced by CLEAR while any input is stale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ros_cw_safety.contract import (
    ALERT_CAUTION,
    ALERT_CLEAR,
    ALERT_DANGER,
    ALERT_FAULT,
    ALERT_LEVELS,
)
from ros_cw_safety.zones.config import GeofenceConfig, MachineConfig
from ros_cw_safety.zones.framework import MACHINE_OPERATED, MACHINE_STOPPED, Agent
from ros_cw_safety.zones.geometry import (
    MOTION_AREA_NAME,
    SOURCE_MOTION_AREA,
    MachinePose,
    SweptArea,
    Zone,
    time_to_entry_s,
)
from ros_cw_safety.zones.pit import PitDetector
from ros_cw_safety.zones.site_file import SiteModel
from shapely.geometry import Point

_RANK = {lvl: i for i, lvl in enumerate(ALERT_LEVELS)}
INPUT_POINTS = 'points'
INPUT_ODOM = 'odom'
INPUT_TRACKS = 'tracks'
INPUT_IDENTITIES = 'identities'
INPUT_SENSOR = 'sensor'  # the driver's /diagnostics says ERROR or STALE
OUTDOOR = 'outdoor'
BUCKET_ZONE = 'bucket'


def rank(level: str) -> int:
    """Order of the alert levels: CLEAR < CAUTION < DANGER < FAULT."""
    return _RANK[level]


def max_level(levels: list[str]) -> str:
    """Highest of ``levels`` (CLEAR for none)."""
    return max(levels, key=rank, default=ALERT_CLEAR)


class InputMonitor:
    """
    Ages of the decision's inputs on one clock (ns); a needed input never seen is stale.

    ``stale(now_ns)`` lists the needed inputs older than their limit, the sensor when its
    driver reports an error, and identities when they were seen once and then stopped (named
    but not a fault: tracks still alert without names).
    """

    def __init__(self, limits_s: dict[str, float], needed: tuple[str, ...]) -> None:
        self.limits_s = dict(limits_s)
        self.needed = tuple(needed)
        self._last: dict[str, int] = {}
        self._sensor_error = ''

    def seen(self, name: str, now_ns: int) -> None:
        """An input arrived at ``now_ns``."""
        self._last[name] = now_ns

    def age_s(self, name: str, now_ns: int) -> float:
        """Seconds since ``name`` arrived (inf if never)."""
        last = self._last.get(name)
        return math.inf if last is None else (now_ns - last) * 1e-9

    def set_sensor_error(self, reason: str) -> None:
        """The driver's health: '' when OK, else what it reported."""
        self._sensor_error = reason

    @property
    def sensor_error(self) -> str:
        """What the driver reported ('' when OK)."""
        return self._sensor_error

    def faults(self, now_ns: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(stale needed inputs incl. the sensor, other stale inputs)."""
        needed = [n for n in self.needed if self.age_s(n, now_ns) > self.limits_s[n]]
        if self._sensor_error:
            needed.append(INPUT_SENSOR)
        other = [n for n, t in self._last.items()
                 if n not in self.needed and n in self.limits_s
                 and (now_ns - t) * 1e-9 > self.limits_s[n]]
        return tuple(needed), tuple(other)


@dataclass(frozen=True)
class Bucket:
    """The bucket modifier (from the tracker's bucket track), odom."""

    x_m: float
    y_m: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    last_seen_ns: int = 0


class MachineState:
    """Operated or stopped, from the swing rate, travel speed and bucket speed."""

    def __init__(self, cfg: MachineConfig) -> None:
        self.cfg = cfg
        self._prev: tuple[int, MachinePose] | None = None
        self._last_motion_ns: int | None = None
        self.swing_rate_rad_s = 0.0  # signed, rad/s (counter-clockwise positive)
        self.travel_speed_mps = 0.0
        self.rate_stamp_ns: int | None = None  # odometry stamp the rates were measured at

    def update(self, stamp_ns: int, pose: MachinePose, bucket: Bucket | None,
               pose_stamp_ns: int | None = None) -> str:
        """
        Fold one revolution in; returns operated | stopped.

        ``pose_stamp_ns``: the stamp of the odometry the pose came from (default
        ``stamp_ns``). Rates are taken between distinct odometry samples: a revolution decided
        before its odometry arrived reuses the last pose, which is no evidence of standing still.
        """
        cfg = self.cfg
        ps = stamp_ns if pose_stamp_ns is None else pose_stamp_ns
        if self._last_motion_ns is None:
            # Unknown at start: assume operated (fail safe) until it was still for the hold.
            self._last_motion_ns = stamp_ns
        if self._prev is not None:
            t0, p0 = self._prev
            dt = (ps - t0) * 1e-9
            if dt > 1e-3:
                dyaw = math.remainder(pose.yaw_rad - p0.yaw_rad, math.tau)
                self.swing_rate_rad_s = dyaw / dt
                self.travel_speed_mps = math.hypot(pose.x_m - p0.x_m, pose.y_m - p0.y_m) / dt
                self._prev = (ps, pose)
                self.rate_stamp_ns = ps
        else:
            self._prev = (ps, pose)
        moving = (abs(self.swing_rate_rad_s) > cfg.operating_swing_rate_rad_s
                  or self.travel_speed_mps > cfg.operating_travel_speed_mps)
        # Stopped needs evidence: a bucket seen and still. Without a fresh bucket track the
        # front cannot be seen (a fixed scanner sees no swing in its odometry), so the machine
        # counts as operated (fail safe: a worker in the area of a digging machine whose bucket
        # was lost got only CAUTION for 20 s on fixed_site).
        if bucket is None or math.hypot(bucket.vx_mps, bucket.vy_mps) > \
                cfg.operating_bucket_speed_mps:
            moving = True
        if moving:
            self._last_motion_ns = stamp_ns
        return self.state(stamp_ns)

    def state(self, stamp_ns: int) -> str:
        """State at ``stamp_ns``."""
        if self._last_motion_ns is None:
            return MACHINE_OPERATED
        idle_s = (stamp_ns - self._last_motion_ns) * 1e-9
        return MACHINE_OPERATED if idle_s <= self.cfg.operating_hold_s else MACHINE_STOPPED


@dataclass(frozen=True)
class RawLevel:
    """One classification of one agent against every fence."""

    level: str
    zone: str
    category: str
    distance_to_bucket_m: float
    time_to_entry_s: float


@dataclass(frozen=True)
class AgentAlert:
    """The debounced alert of one agent."""

    agent: Agent
    level: str
    zone: str
    zone_category: str
    distance_to_bucket_m: float
    time_to_entry_s: float
    lost: bool = False  # track gone; level held for lost_hold_s


@dataclass(frozen=True)
class AlertEvent:
    """An agent's alert level changed (enter: raised from CLEAR; exit: back to CLEAR)."""

    stamp_ns: int
    track_id: int
    kind: str  # enter | change | exit
    level: str
    previous: str
    zone: str


@dataclass(frozen=True)
class Transgression:
    """One DANGER episode of one agent, for the site records."""

    start_ns: int
    end_ns: int
    track_id: int
    worker_id: str
    worker_name: str
    zone: str
    zone_category: str
    min_distance_to_bucket_m: float

    @property
    def duration_s(self) -> float:
        """Length of the episode."""
        return (self.end_ns - self.start_ns) * 1e-9


@dataclass
class _AgentState:
    agent: Agent
    level: str = ALERT_CLEAR
    zone: str = ''
    category: str = OUTDOOR
    raw: RawLevel | None = None
    up_count: int = 0
    up_level: str = ALERT_CLEAR
    low_since_ns: int | None = None
    last_seen_ns: int = 0
    danger_start_ns: int | None = None
    danger_zone: tuple[str, str] = ('', '')
    min_bucket_m: float = math.inf


@dataclass
class Step:
    """What one revolution produced."""

    stamp_ns: int
    alerts: list[AgentAlert] = field(default_factory=list)
    events: list[AlertEvent] = field(default_factory=list)
    transgressions: list[Transgression] = field(default_factory=list)
    zones_changed: bool = False
    machine_state: str = MACHINE_OPERATED

    @property
    def level(self) -> str:
        """Highest agent level (without faults)."""
        return max_level([a.level for a in self.alerts])


def overall_level(agent_level: str, needed_faults: tuple[str, ...]) -> str:
    """The overall level: FAULT while any needed input is stale, else the agents' highest."""
    return ALERT_FAULT if needed_faults else agent_level


class GeofenceEngine:
    """Every agent against every zone and the bucket, once per revolution."""

    def __init__(self, cfg: GeofenceConfig, site: SiteModel) -> None:
        self.cfg = cfg
        self.site = site
        self.swept = SweptArea(cfg.machine, cfg.motion_area) if site.derive_motion_area else None
        self.pit = PitDetector(cfg.pit) if site.derive_pit else None
        self.machine = MachineState(cfg.machine)
        self.pose: MachinePose | None = None
        self.bucket: Bucket | None = None
        self._agents: dict[int, _AgentState] = {}
        self._pit_changed = False
        # track id -> [appeared inside the motion area, last seen ns, judged a machine part]
        self._births: dict[int, list] = {}
        self.swing_rates_rad_s: list[float] = []  # signed: odometry, bucket

    # --- zones ---------------------------------------------------------------------------
    @property
    def motion_area(self):  # noqa: ANN201 - Polygon | MultiPolygon | None
        """The current motion area in odom (None before the first machine pose)."""
        return self.swept.polygon if self.swept is not None else None

    def zones(self) -> list[Zone]:
        """Every zone in odom now: configured (machine-relative ones placed), motion area, pits."""
        out = []
        for z in self.site.zones:
            poly = z.in_odom(self.pose)
            if poly is not None:
                out.append(Zone(z.name, z.category, z.alert_level, poly, 'odom', z.source))
        area = self.motion_area
        if area is not None and not area.is_empty:
            out.append(Zone(MOTION_AREA_NAME, 'semi_outdoor', ALERT_DANGER, area, 'odom',
                            SOURCE_MOTION_AREA))
        if self.pit is not None:
            out.extend(self.pit.zones)
        return out

    def fold_cloud(self, xyz_odom, ground_mask=None) -> bool:  # noqa: ANN001 - numpy arrays
        """Fold a cloud (odom) into the pit map; True when the pit fences changed."""
        if self.pit is None:
            return False
        changed = self.pit.update(xyz_odom, ground_mask)
        self._pit_changed |= changed
        return changed

    # --- one revolution ------------------------------------------------------------------
    def step(
        self, stamp_ns: int, pose: MachinePose | None, agents: list[Agent],
        bucket: Bucket | None, pose_stamp_ns: int | None = None,
    ) -> Step:
        """
        Decide every agent's level for the revolution stamped ``stamp_ns``.

        ``pose_stamp_ns``: stamp of the odometry ``pose`` came from (default ``stamp_ns``);
        swing and travel rates are measured between distinct odometry stamps.
        """
        cfg = self.cfg
        out = Step(stamp_ns)
        if bucket is not None and (stamp_ns - bucket.last_seen_ns) * 1e-9 > \
                cfg.machine.bucket_stale_s:
            bucket = None
        if bucket is not None and pose is not None:
            r_bucket = math.hypot(bucket.x_m - pose.x_m, bucket.y_m - pose.y_m)
            if r_bucket < cfg.machine.min_reach_m or r_bucket > (
                    cfg.machine.max_reach_m + cfg.machine.bucket_reach_tolerance_m):
                bucket = None  # self-returns, or a worker beyond the reach classed as bucket
        if pose is not None:
            out.machine_state = self.machine.update(stamp_ns, pose, bucket, pose_stamp_ns)
        self._update_swing_rate(stamp_ns, pose, bucket)
        self.bucket = bucket
        moved = pose is not None and (self.pose is None or pose != self.pose)
        self.pose = pose
        if pose is not None:
            if self.swept is not None:
                before = self.swept.polygon
                after = self.swept.update(stamp_ns, pose, (bucket.x_m, bucket.y_m)
                                          if bucket is not None else None)
                out.zones_changed |= before is None or not before.equals(after)
            out.zones_changed |= moved and any(z.frame_id != 'odom' for z in self.site.zones)
        else:
            out.machine_state = self.machine.state(stamp_ns)
        out.zones_changed |= self._pit_changed
        self._pit_changed = False
        operated = out.machine_state == MACHINE_OPERATED
        zones = [z for z in self.zones() if z.source != SOURCE_MOTION_AREA]
        present = set()
        self._note_births(stamp_ns, agents)
        for agent in agents:
            if cfg.alert.require_confirmed and not agent.confirmed:
                continue
            if agent.height_m > cfg.alert.max_person_height_m:
                continue  # taller than a person: part of the machine or a vehicle
            if self.is_machine_part(agent):
                continue  # appeared on the machine and moves with it
            present.add(agent.track_id)
            enter = self._classify(agent, bucket, zones, operated, widen=False)
            hold = self._classify(agent, bucket, zones, operated, widen=True)
            st = self._agents.get(agent.track_id)
            if st is None:
                st = self._agents[agent.track_id] = _AgentState(agent)
            st.agent = agent
            st.last_seen_ns = stamp_ns
            self._advance(st, stamp_ns, enter, hold, out)
        for track_id in list(self._agents):
            if track_id in present:
                continue
            st = self._agents[track_id]
            if (stamp_ns - st.last_seen_ns) * 1e-9 > cfg.alert.lost_hold_s:
                self._end_danger(st, stamp_ns, out)
                if st.level != ALERT_CLEAR:
                    out.events.append(AlertEvent(stamp_ns, track_id, 'exit', ALERT_CLEAR,
                                                 st.level, st.zone))
                del self._agents[track_id]
        for track_id, st in sorted(self._agents.items()):
            raw = st.raw
            out.alerts.append(AgentAlert(
                st.agent, st.level, st.zone, st.category,
                raw.distance_to_bucket_m if raw else math.inf,
                raw.time_to_entry_s if raw else math.inf,
                lost=track_id not in present))
        return out

    def close(self, stamp_ns: int) -> list[Transgression]:
        """End every open DANGER episode (shutdown) and return them."""
        out = Step(stamp_ns)
        for st in self._agents.values():
            self._end_danger(st, stamp_ns, out)
        return out.transgressions

    # --- machine parts seen as workers --------------------------------------------------
    def _update_swing_rate(self, stamp_ns: int, pose: MachinePose | None,
                           bucket: Bucket | None) -> None:
        """
        Signed swing rates (rad/s): from odometry, and the bucket's turn about the centre.

        The odometry rate is the machine state's, taken between distinct odometry stamps and
        used while no newer odometry arrived (up to ``odom_rate_hold_s``): the tracks of a
        revolution often arrive before its odometry, and the pose repeated from the previous
        revolution measured a swing of 0 rad/s, so a bucket ghost seen as a worker passed for
        a person standing still (backhoe_swing, one false DANGER).
        """
        self.swing_rates_rad_s = []
        m = self.machine
        if pose is not None and m.rate_stamp_ns is not None and \
                (stamp_ns - m.rate_stamp_ns) * 1e-9 <= self.cfg.machine.odom_rate_hold_s:
            self.swing_rates_rad_s.append(m.swing_rate_rad_s)
        if pose is not None and bucket is not None:
            rx, ry = bucket.x_m - pose.x_m, bucket.y_m - pose.y_m
            r2 = rx * rx + ry * ry
            if r2 > 1e-6:
                self.swing_rates_rad_s.append((rx * bucket.vy_mps - ry * bucket.vx_mps) / r2)

    def _note_births(self, stamp_ns: int, agents: list[Agent]) -> None:
        """Remember where each worker track was first seen: inside the motion area or not."""
        area = self.motion_area
        hold_ns = int(self.cfg.alert.lost_hold_s * 1e9)
        for agent in agents:
            inside = (area is not None and not area.is_empty
                      and area.distance(Point(agent.x_m, agent.y_m)) <= 0.0)
            first = self._births.get(agent.track_id)
            if first is None:
                self._births[agent.track_id] = [inside, stamp_ns, False]
            else:
                first[1] = stamp_ns
                if not inside:  # out of the area: from now on it is a track from outside
                    first[0] = first[2] = False
        for tid in [t for t, (_, last, _) in self._births.items() if stamp_ns - last > hold_ns]:
            del self._births[tid]

    @property
    def sensor_on_machine(self) -> bool:
        """The sensor sits on the upper structure (its odometry heading is the swing)."""
        m = self.cfg.machine
        return (abs(m.sensor_offset_x_m) <= m.body_length_m / 2.0
                and abs(m.sensor_offset_y_m) <= m.body_width_m / 2.0)

    def is_machine_part(self, agent: Agent) -> bool:
        """
        True for a worker track that is a part of the machine (boom, arm, bucket, cab).

        Only a track that appeared inside the motion area qualifies: a person entering comes
        from outside, and such a track is never filtered, so no real entry is delayed. It is a
        machine part when it lies within half the body width (plus ``machine_part_margin_m``)
        of the swing centre, under the upper structure at any heading; or when it lies on the
        upper structure outline or the boom/arm strip out to the reach (around the odometry
        heading of a machine-mounted sensor or the swing centre -> bucket line, plus the
        margin) and moves with the swing (velocity within ``machine_part_rigid_mps`` plus half
        the swing speed of omega x r at its position): a person standing there while the
        machine swings does not move with it. Both need motion of at least
        ``machine_part_min_speed_mps`` (the track's speed in the core disc, the swing's at the
        track otherwise): without it a part and a person standing still look the same, and the
        person is kept. Once judged a machine part, a track stays one
        until it is seen outside the motion area (a person does not step out of the machine).
        """
        a = self.cfg.alert
        pose = self.pose
        if not a.machine_part_filter or pose is None:
            return False
        born = self._births.get(agent.track_id)
        if born is None or not born[0]:
            return False
        if born[2]:
            return True  # once a machine part, one until it is seen outside the motion area
        born[2] = self._on_machine_moving_with_it(agent)
        return born[2]

    def _on_machine_moving_with_it(self, agent: Agent) -> bool:
        a, m = self.cfg.alert, self.cfg.machine
        pose = self.pose
        g = a.machine_part_margin_m
        rx, ry = agent.x_m - pose.x_m, agent.y_m - pose.y_m
        moving = math.hypot(agent.vx_mps, agent.vy_mps) >= a.machine_part_min_speed_mps
        if math.hypot(rx, ry) <= m.body_width_m / 2.0 + g:
            return moving  # carried round by the turning upper structure
        headings = [pose.yaw_rad] if self.sensor_on_machine else []
        if self.bucket is not None:
            headings.append(math.atan2(self.bucket.y_m - pose.y_m, self.bucket.x_m - pose.x_m))
        reach = self.swept.reach_m if self.swept is not None else m.max_reach_m
        on_machine = False
        for heading in headings:
            c, s = math.cos(heading), math.sin(heading)
            lx, ly = c * rx + s * ry, -s * rx + c * ry
            on_body = abs(lx) <= m.body_length_m / 2.0 + g and abs(ly) <= m.body_width_m / 2.0 + g
            on_arm = -g <= lx <= reach + g and abs(ly) <= m.arm_width_m / 2.0 + g
            on_machine |= on_body or on_arm
        if not on_machine:
            return False
        for w in self.swing_rates_rad_s:
            v_rigid = abs(w) * math.hypot(rx, ry)
            if v_rigid < a.machine_part_min_speed_mps:
                continue  # no swing: a part and a person standing still look the same
            if math.hypot(agent.vx_mps + w * ry, agent.vy_mps - w * rx) <= \
                    a.machine_part_rigid_mps + 0.5 * v_rigid:
                return True
        return False

    # --- internals -----------------------------------------------------------------------
    def _classify(self, agent: Agent, bucket: Bucket | None, zones: list[Zone],
                  operated: bool, widen: bool) -> RawLevel:
        a = self.cfg.alert
        h = a.hysteresis_m if widen else 0.0
        p = Point(agent.x_m, agent.y_m)
        found: list[tuple[str, str, str]] = []
        d_bucket = math.inf
        if bucket is not None:
            d_bucket = math.hypot(agent.x_m - bucket.x_m, agent.y_m - bucket.y_m)
            if d_bucket <= a.danger_radius_m + h and (operated or a.bucket_danger_when_stopped):
                found.append((ALERT_DANGER, BUCKET_ZONE, 'semi_outdoor'))
        tte = math.inf
        area = self.motion_area
        if area is not None and not area.is_empty:
            d_area = area.distance(p)  # 0 inside
            if d_area <= h:
                found.append((ALERT_DANGER if operated else ALERT_CAUTION, MOTION_AREA_NAME,
                              'semi_outdoor'))
                tte = 0.0
            else:
                if d_area <= a.caution_buffer_m + h:
                    found.append((ALERT_CAUTION, MOTION_AREA_NAME, 'semi_outdoor'))
                tte = time_to_entry_s(area, agent.x_m, agent.y_m, agent.vx_mps, agent.vy_mps,
                                      a.caution_time_to_entry_s, a.min_speed_mps)
                if tte <= a.caution_time_to_entry_s:
                    found.append((ALERT_CAUTION, MOTION_AREA_NAME, 'semi_outdoor'))
        inside_zone: tuple[str, str] | None = None
        for z in zones:
            if z.polygon.distance(p) <= h:
                found.append((z.alert_level, z.name, z.category))
                if inside_zone is None:
                    inside_zone = (z.name, z.category)
        if found:
            level, zone, category = max(found, key=lambda f: rank(f[0]))
            if level == ALERT_CLEAR and inside_zone is not None:
                zone, category = inside_zone
        else:
            level, zone, category = ALERT_CLEAR, '', OUTDOOR
        return RawLevel(level, zone, category, d_bucket, tte)

    def _advance(self, st: _AgentState, stamp_ns: int, enter: RawLevel, hold: RawLevel,
                 out: Step) -> None:
        a = self.cfg.alert
        st.raw = enter
        st.min_bucket_m = min(st.min_bucket_m, enter.distance_to_bucket_m)
        prev = st.level
        if rank(enter.level) > rank(st.level):
            st.up_count = st.up_count + 1 if st.up_level == enter.level else 1
            st.up_level = enter.level
            st.low_since_ns = None
            if st.up_count >= a.enter_revolutions:
                st.level, st.zone, st.category = enter.level, enter.zone, enter.category
                st.up_count = 0
        elif rank(hold.level) >= rank(st.level):
            st.up_count = 0
            st.low_since_ns = None
            if rank(enter.level) == rank(st.level):
                st.zone, st.category = enter.zone, enter.category
            elif hold.level == st.level:
                st.zone, st.category = hold.zone, hold.category
        else:
            st.up_count = 0
            if st.low_since_ns is None:
                st.low_since_ns = stamp_ns
            if (stamp_ns - st.low_since_ns) * 1e-9 >= a.exit_hold_s:
                st.level, st.zone, st.category = hold.level, hold.zone, hold.category
                st.low_since_ns = None
        if st.level == ALERT_CLEAR and enter.level == ALERT_CLEAR:
            st.zone, st.category = enter.zone, enter.category
        if st.level != prev:
            kind = 'enter' if prev == ALERT_CLEAR else 'exit' if st.level == ALERT_CLEAR \
                else 'change'
            out.events.append(AlertEvent(stamp_ns, st.agent.track_id, kind, st.level, prev,
                                         st.zone))
            if st.level == ALERT_DANGER:
                st.danger_start_ns = stamp_ns
                st.danger_zone = (st.zone, st.category)
                st.min_bucket_m = enter.distance_to_bucket_m
            elif prev == ALERT_DANGER:
                self._end_danger(st, stamp_ns, out)

    def _end_danger(self, st: _AgentState, stamp_ns: int, out: Step) -> None:
        if st.danger_start_ns is None:
            return
        ag = st.agent
        out.transgressions.append(Transgression(
            st.danger_start_ns, stamp_ns, ag.track_id, ag.worker_id, ag.worker_name,
            st.danger_zone[0], st.danger_zone[1], st.min_bucket_m))
        st.danger_start_ns = None
