"""
The papers' space subdivision framework (Sithole & Zlatanova via Nakagawa & Taguchi), pure.

- **agents**: people (worker tracks, identified or not): :class:`Agent`;
- **modifiers**: things that move or change state: the machine (operated / stopped), its
  bucket (moving / stopped), doors (opened / closed): :class:`Modifier`;
- **resources**: static things: pit, cones, rope, chairs, elevator buttons: :class:`Resource`;
- **activities**: events derived from the relative positions and statuses of the three:
  "alerted near a construction vehicle", "working in the pit", "getting on or off the
  elevator", "waiting for the elevator", "calling the elevator", "sitting":
  :class:`ActivityClassifier`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from ros_cw_safety import contract as c
from ros_cw_safety.contract import ALERT_DANGER, FRAME_BASE
from ros_cw_safety.zones.geometry import MOTION_AREA_NAME
from ros_cw_safety.zones.site_file import DoorSpec, ResourceSpec, SiteModel
from shapely.geometry import Point, Polygon

MACHINE_OPERATED = 'operated'
MACHINE_STOPPED = 'stopped'
DOOR_OPENED = 'opened'
DOOR_CLOSED = 'closed'
STATE_UNKNOWN = 'unknown'

ACTIVITY_ALERTED_NEAR_VEHICLE = c.ACTIVITY_NEAR_MACHINE
ACTIVITY_IN_PIT = c.ACTIVITY_IN_PIT
ACTIVITY_ELEVATOR_ON_OFF = c.ACTIVITY_ELEVATOR_GET_ON_OFF
ACTIVITY_WAITING_ELEVATOR = c.ACTIVITY_WAITING_ELEVATOR
ACTIVITY_CALLING_ELEVATOR = c.ACTIVITY_CALLING_ELEVATOR
ACTIVITY_SITTING = c.ACTIVITY_SITTING
ACTIVITY_ACTIVE = 'active'
ACTIVITY_ENDED = 'ended'

_TEXT = {
    ACTIVITY_ALERTED_NEAR_VEHICLE: 'alerted near a construction vehicle',
    ACTIVITY_IN_PIT: 'working in the pit',
    ACTIVITY_ELEVATOR_ON_OFF: 'getting on or off the elevator',
    ACTIVITY_WAITING_ELEVATOR: 'waiting for the elevator',
    ACTIVITY_CALLING_ELEVATOR: 'calling the elevator',
    ACTIVITY_SITTING: 'sitting',
}


@dataclass(frozen=True)
class Agent:
    """A person: one worker track in odom, with its identity when the BLE fusion gave one."""

    track_id: int
    x_m: float
    y_m: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    status: str = 'moving'  # moving | stopping | sitting (tracker)
    occluded: bool = False
    confirmed: bool = True
    worker_id: str = ''
    worker_name: str = ''
    identity: str = ''  # MATCHED | AMBIGUOUS | NO_CANDIDATE | STALE | '' (no identity node)
    height_m: float = math.nan  # top above the ground (tracker); NaN when not given
    age_s: float = math.nan  # since the track was created; NaN when not given

    @property
    def label(self) -> str:
        """How the operator sees the agent: name when identified, else the track number."""
        return self.worker_name or f'track {self.track_id}'


@dataclass(frozen=True)
class Modifier:
    """Something that moves or changes state; ``area`` in odom (None when not placed)."""

    name: str
    kind: str  # machine | bucket | elevator_door
    state: str
    area: Polygon | None = None
    x_m: float = math.nan
    y_m: float = math.nan


@dataclass(frozen=True)
class Resource:
    """A static thing of the site; ``area`` in odom."""

    name: str
    kind: str
    area: Polygon

    @classmethod
    def from_spec(cls, spec: ResourceSpec) -> Resource:
        """The resource a zones file declares."""
        return cls(spec.name, spec.kind, spec.area)


@dataclass(frozen=True)
class Activity:
    """One activity of one agent (machine readable + the annotation text)."""

    kind: str
    agent_id: int
    subject: str  # the modifier, resource or zone it relates to
    state: str  # active | ended
    start_ns: int
    text: str
    x_m: float = math.nan
    y_m: float = math.nan

    @property
    def key(self) -> str:
        """Status name on the activities topic."""
        return f'activity/{self.kind}/{self.agent_id}'


def door_state(spec: DoorSpec, xyz_odom: np.ndarray) -> str:
    """
    Opened or closed from the points on the door leaf.

    ``xyz_odom``: (N, 3) float, m, odom. A closed door is a surface inside the door polygon
    and height band; an opened one lets the beams through into the car.
    """
    z = xyz_odom[:, 2]
    band = (z >= spec.z_min_m) & (z <= spec.z_max_m)
    if not band.any():
        return DOOR_OPENED
    inside = shapely.contains_xy(spec.area, xyz_odom[band, 0], xyz_odom[band, 1])
    return DOOR_CLOSED if int(inside.sum()) >= spec.closed_min_points else DOOR_OPENED


@dataclass
class ActivityConfig:
    """Distances and times of the activity rules."""

    door_reach_m: float = 0.8  # within this of an opened door: getting on or off
    waiting_reach_m: float = 2.0  # stopping within this of a closed door: waiting (as truth)
    waiting_min_s: float = 2.0
    button_reach_m: float = 0.8
    chair_reach_m: float = 0.8
    # alert levels that make "alerted near a construction vehicle": DANGER is inside the motion
    # area of an operated machine (the simulator's truth means the same); CAUTION (a stopped
    # machine, the margin, the rear blind spot) stays an alert without the activity
    near_vehicle_levels: tuple[str, ...] = (ALERT_DANGER,)
    hold_s: float = 1.0  # an activity not seen for up to this long is still active (a track
    # flickering at a door's edge or an occluded revolution is one activity, not several)


@dataclass
class _Open:
    activity: Activity
    seen_ns: int


@dataclass
class ActivityClassifier:
    """Derives activities per revolution from agents, their alert levels, modifiers, resources."""

    cfg: ActivityConfig = field(default_factory=ActivityConfig)
    # zones where a CAUTION / DANGER is "alerted near a construction vehicle": the machine's
    # motion area and the fences that swing with it (:func:`vehicle_zones`); None: every
    # semi_outdoor zone (an elevator hall's door fences are semi_outdoor but no vehicle's)
    vehicle_zones: frozenset[str] | None = None
    _open: dict[str, _Open] = field(default_factory=dict)
    _waiting_since: dict[tuple[int, str], int] = field(default_factory=dict)

    def update(
        self,
        stamp_ns: int,
        agents: list[Agent],
        levels: dict[int, tuple[str, str, str]],
        modifiers: list[Modifier],
        resources: list[Resource],
    ) -> list[Activity]:
        """
        Activities at ``stamp_ns``: every active one, plus those that just ended.

        ``levels``: track id -> (alert level, zone name, zone category).
        """
        found: dict[str, tuple[str, int, str, float, float, int | None]] = {}

        def add(kind: str, agent: Agent, subject: str, since: int | None = None) -> None:
            found[f'activity/{kind}/{agent.track_id}'] = (kind, agent.track_id, subject,
                                                          agent.x_m, agent.y_m, since)

        doors = [m for m in modifiers if m.kind == 'elevator_door' and m.area is not None]
        machine = next((m for m in modifiers if m.kind == 'machine'), None)
        waiting_now: set[tuple[int, str]] = set()
        # Declared waiting areas (in front of the doors, hall side) define waiting; the
        # distance to a closed door is the fallback without them (it cannot tell the hall from
        # the inside of the car).
        has_waiting_areas = any(r.kind == 'waiting_area' for r in resources)
        for agent in agents:
            p = Point(agent.x_m, agent.y_m)
            level, zone, category = levels.get(agent.track_id, ('', '', ''))
            if (level in self.cfg.near_vehicle_levels and category == 'semi_outdoor'
                    and (self.vehicle_zones is None or zone in self.vehicle_zones)):
                add(ACTIVITY_ALERTED_NEAR_VEHICLE, agent, machine.name if machine else zone)
            if category == 'semi_underground':
                add(ACTIVITY_IN_PIT, agent, zone)
            for door in doors:
                d = door.area.distance(p)
                if (door.state == DOOR_OPENED and d <= self.cfg.door_reach_m
                        and agent.status == 'moving'):
                    add(ACTIVITY_ELEVATOR_ON_OFF, agent, door.name)
                elif (not has_waiting_areas and door.state == DOOR_CLOSED
                      and d <= self.cfg.waiting_reach_m
                      and agent.status in ('stopping', 'sitting')):
                    key = (agent.track_id, door.name)
                    waiting_now.add(key)
                    since = self._waiting_since.setdefault(key, stamp_ns)
                    if (stamp_ns - since) * 1e-9 >= self.cfg.waiting_min_s:
                        add(ACTIVITY_WAITING_ELEVATOR, agent, door.name, since)
            for res in resources:
                d = res.area.distance(p)
                if res.kind == 'elevator_button' and d <= self.cfg.button_reach_m \
                        and agent.status != 'moving':
                    add(ACTIVITY_CALLING_ELEVATOR, agent, res.name)
                elif res.kind == 'chair' and d <= self.cfg.chair_reach_m \
                        and agent.status == 'sitting':
                    add(ACTIVITY_SITTING, agent, res.name)
                elif res.kind == 'waiting_area' and d <= 0.0 and agent.status != 'moving':
                    key = (agent.track_id, res.name)
                    waiting_now.add(key)
                    since = self._waiting_since.setdefault(key, stamp_ns)
                    if (stamp_ns - since) * 1e-9 >= self.cfg.waiting_min_s:
                        add(ACTIVITY_WAITING_ELEVATOR, agent, res.name, since)
        for key in list(self._waiting_since):
            if key not in waiting_now:
                del self._waiting_since[key]
        out: list[Activity] = []
        for key, (kind, agent_id, subject, x, y, since) in found.items():
            prev = self._open.get(key)
            # a waiting activity starts when the agent stopped there (reported waiting_min_s on)
            start = prev.activity.start_ns if prev and prev.activity.subject == subject \
                else (stamp_ns if since is None else since)
            act = Activity(kind, agent_id, subject, ACTIVITY_ACTIVE, start,
                           _TEXT.get(kind, kind), x, y)
            self._open[key] = _Open(act, stamp_ns)
            out.append(act)
        for key in [k for k in self._open if k not in found]:
            held = self._open[key]
            if 0 <= (stamp_ns - held.seen_ns) * 1e-9 < self.cfg.hold_s:
                out.append(held.activity)  # unseen for less than hold_s: still active
                continue
            a = self._open.pop(key).activity
            out.append(Activity(a.kind, a.agent_id, a.subject, ACTIVITY_ENDED, a.start_ns,
                                a.text, a.x_m, a.y_m))
        return out


def vehicle_zones(site: SiteModel) -> frozenset[str]:
    """
    The zones of ``site`` that belong to the machine.

    Its derived motion area and the fences in base_link (they swing with the upper structure).
    """
    return frozenset({MOTION_AREA_NAME} | {z.name for z in site.zones
                                           if z.frame_id == FRAME_BASE})
