"""
The zones YAML: configured fences, resources and state-changing modifiers of one site.

.. code-block:: yaml

    version: 1
    frame_id: odom              # default frame of every polygon: odom | base_link
    sensor_pose_in_plan:        # optional: where the sensor is installed in the site plan
      {x: 0.3, y: 0.3, yaw_deg: 45.0}   # m, m, deg (counter-clockwise from the plan's x axis)
    derived:
      motion_area: true         # semi_outdoor fence swept by bucket, arm and upper structure
      pit: true                 # semi_underground fences from ground below the site level
    zones:                      # configured fences
      - name: spoil_heap        # unique; [A-Za-z0-9_-]
        category: outdoor       # outdoor | semi_outdoor | semi_underground | underground
        alert_level: CAUTION    # CLEAR | CAUTION | DANGER: level of an agent inside
        frame_id: odom          # optional, overrides the default
        polygon: [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 0.0]]  # closed: last == first
    resources:                  # static things agents interact with (papers' "resources")
      - name: cone_1
        kind: cone              # pit | cone | rope | chair | elevator_button | waiting_area | ...
        position: [6.0, 2.0]    # a point with radius_m, or a closed polygon
        radius_m: 0.5
    modifiers:                  # things that change state, seen in the point cloud
      - name: elevator_1_door
        kind: elevator_door     # state opened | closed from points inside the polygon
        polygon: [[...], ...]
        z_min_m: -0.5           # height band of the door leaf, odom
        z_max_m: 1.0
        closed_min_points: 15   # at least this many points in the band: closed

With ``sensor_pose_in_plan`` every odom-frame polygon and position of the file (zones,
resources, door modifiers) is given in the site plan's coordinates (e.g. the hall drawing, its
corner at the origin) and moved into odom at load: odom is the sensor's pose at the first
revolution, so a plan point p is ``R(-yaw) (p - (x, y))`` in odom. Heights (a door's z band)
stay relative to the sensor. base_link zones swing with the machine and are not moved. Without
the key, plan == odom.

The machine and its bucket are modifiers too; they come from odometry and the bucket track.
A file is refused (ZonesFileError naming the item) for an open, self-intersecting or
degenerate polygon, an unknown frame, category or level, duplicate names, unknown keys, or a
zone set that would be empty.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import yaml
from ros_cw_safety.contract import (
    ALERT_CAUTION,
    ALERT_CLEAR,
    ALERT_DANGER,
    FRAME_ODOM,
    ZONE_CATEGORIES,
)
from ros_cw_safety.zones.errors import ZonesFileError
from ros_cw_safety.zones.geometry import ZONE_FRAMES, Zone
from shapely import affinity
from shapely.geometry import Point, Polygon
from shapely.validation import explain_validity

ZONE_ALERT_LEVELS = (ALERT_CLEAR, ALERT_CAUTION, ALERT_DANGER)
MODIFIER_KINDS = ('elevator_door',)
_NAME_RE = re.compile(r'^[A-Za-z0-9_\-]+$')
_TOP_KEYS = {'version', 'frame_id', 'derived', 'zones', 'resources', 'modifiers',
             'sensor_pose_in_plan'}
_POSE_KEYS = {'x', 'y', 'yaw_deg'}
_ZONE_KEYS = {'name', 'category', 'alert_level', 'frame_id', 'polygon'}
_RESOURCE_KEYS = {'name', 'kind', 'frame_id', 'polygon', 'position', 'radius_m'}
_MODIFIER_KEYS = {'name', 'kind', 'frame_id', 'polygon', 'z_min_m', 'z_max_m',
                  'closed_min_points'}
_DERIVED_KEYS = {'motion_area', 'pit'}


@dataclass(frozen=True)
class ResourceSpec:
    """A static thing of the site (cone, rope, chair, elevator button, waiting area)."""

    name: str
    kind: str
    area: Polygon  # odom (a point resource is its disc of radius_m)
    frame_id: str = FRAME_ODOM


@dataclass(frozen=True)
class DoorSpec:
    """A door-like modifier whose state is read from the points in its polygon."""

    name: str
    kind: str
    area: Polygon
    z_min_m: float
    z_max_m: float
    closed_min_points: int
    frame_id: str = FRAME_ODOM


@dataclass(frozen=True)
class SiteModel:
    """Everything a zones file describes."""

    zones: tuple[Zone, ...]
    resources: tuple[ResourceSpec, ...]
    doors: tuple[DoorSpec, ...]
    derive_motion_area: bool
    derive_pit: bool
    origin: str = '<zones>'
    sensor_pose_in_plan: tuple[float, float, float] | None = None  # x m, y m, yaw deg


    def describe(self) -> str:
        """One line for the start-up log."""
        derived = [n for n, on in (('motion_area', self.derive_motion_area),
                                   ('pit', self.derive_pit)) if on]
        return (f'{len(self.zones)} configured zone(s) [{", ".join(z.name for z in self.zones)}],'
                f' derived [{", ".join(derived) or "none"}], {len(self.resources)} resource(s),'
                f' {len(self.doors)} door modifier(s) from {self.origin}'
                + ('' if self.sensor_pose_in_plan is None else
                   ' (plan coordinates; sensor at x {:.2f} y {:.2f} yaw {:.1f} deg)'.format(
                       *self.sensor_pose_in_plan)))


def _fail(origin: str, where: str, what: str) -> ZonesFileError:
    return ZonesFileError(f'{origin}: {where}: {what}')


def _check_keys(origin: str, where: str, item: Mapping[str, Any], known: set[str]) -> None:
    unknown = sorted(set(item) - known)
    if unknown:
        known_list = ', '.join(sorted(known))
        raise _fail(origin, where, f'unknown key {unknown[0]!r} (known: {known_list})')


def _ring(origin: str, where: str, raw: Any) -> Polygon:
    if not isinstance(raw, (list, tuple)) or not raw:
        raise _fail(origin, where, 'polygon must be a list of [x, y] vertices')
    pts: list[tuple[float, float]] = []
    for i, v in enumerate(raw):
        if (not isinstance(v, (list, tuple)) or len(v) != 2
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
                or not all(math.isfinite(c) for c in v)):
            raise _fail(origin, where, f'vertex {i} must be [x, y] with finite numbers, got {v!r}')
        pts.append((float(v[0]), float(v[1])))
    if pts[0] != pts[-1]:
        raise _fail(origin, where, f'polygon is open: first vertex {list(pts[0])} != last '
                    f'{list(pts[-1])} (repeat the first vertex at the end to close it)')
    if len(set(pts)) < 3 or len(pts) < 4:
        raise _fail(origin, where, 'polygon needs at least 3 distinct vertices')
    poly = Polygon(pts)
    if not poly.is_valid:
        raise _fail(origin, where, f'invalid polygon ({explain_validity(poly)}); '
                    'a fence must not cross itself')
    if poly.area <= 1e-6:
        raise _fail(origin, where, 'polygon has no area')
    return poly


def _frame(origin: str, where: str, item: Mapping[str, Any], default: str) -> str:
    frame = item.get('frame_id', default)
    if frame not in ZONE_FRAMES:
        raise _fail(origin, where, f'frame_id {frame!r} is not supported (use '
                    f'{" or ".join(ZONE_FRAMES)}: odom = site, '
                    'base_link = swings with the machine)')
    return frame


def _name(origin: str, where: str, item: Mapping[str, Any], seen: set[str]) -> str:
    name = item.get('name')
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise _fail(origin, where, f'name must match [A-Za-z0-9_-]+, got {name!r}')
    if name in seen:
        raise _fail(origin, where, f'duplicate name {name!r}')
    seen.add(name)
    return name


def _items(origin: str, doc: Mapping[str, Any], key: str) -> list[Mapping[str, Any]]:
    raw = doc.get(key) or []
    if not isinstance(raw, list) or not all(isinstance(i, dict) for i in raw):
        raise _fail(origin, key, 'must be a list of mappings')
    return raw


def _pose(origin: str, doc: Mapping[str, Any]) -> tuple[float, float, float] | None:
    raw = doc.get('sensor_pose_in_plan')
    if raw is None:
        return None
    where = 'sensor_pose_in_plan'
    if not isinstance(raw, dict):
        raise _fail(origin, where, f'must be a mapping {{x, y, yaw_deg}}, got {raw!r}')
    _check_keys(origin, where, raw, _POSE_KEYS)
    out = []
    for k in ('x', 'y', 'yaw_deg'):
        if k not in raw:
            raise _fail(origin, f'{where}.{k}', 'missing (give x, y in m and yaw_deg)')
        v = raw[k]
        if (not isinstance(v, (int, float)) or isinstance(v, bool)
                or not math.isfinite(v)):
            raise _fail(origin, f'{where}.{k}', f'must be a finite number, got {v!r}')
        out.append(float(v))
    return out[0], out[1], out[2]


def plan_to_odom(geom: Any, pose: tuple[float, float, float] | None) -> Any:
    """A plan-coordinate shapely geometry in odom, for a sensor at ``pose`` (x, y, yaw_deg)."""
    if pose is None:
        return geom
    x, y, yaw_deg = pose
    return affinity.rotate(affinity.translate(geom, -x, -y), -yaw_deg, origin=(0.0, 0.0))


def parse_site(doc: Any, origin: str = '<zones>') -> SiteModel:
    """Validate a parsed zones YAML document; raises ZonesFileError naming the bad item."""
    if not isinstance(doc, dict):
        raise _fail(origin, 'top level', 'must be a mapping with a zones list')
    _check_keys(origin, 'top level', doc, _TOP_KEYS)
    if doc.get('version', 1) != 1:
        raise _fail(origin, 'version', f'only version 1 is known, got {doc.get("version")!r}')
    if 'zones' not in doc:
        raise _fail(origin, 'top level',
                    'no zones key (write zones: [] to use derived zones only)')
    default_frame = doc.get('frame_id', FRAME_ODOM)
    if default_frame not in ZONE_FRAMES:
        raise _fail(origin, 'frame_id', f'{default_frame!r} is not supported (use '
                    f'{" or ".join(ZONE_FRAMES)})')
    pose = _pose(origin, doc)
    derived = doc.get('derived') or {}
    if not isinstance(derived, dict):
        raise _fail(origin, 'derived', 'must be a mapping')
    _check_keys(origin, 'derived', derived, _DERIVED_KEYS)
    for k, v in derived.items():
        if not isinstance(v, bool):
            raise _fail(origin, f'derived.{k}', f'must be true or false, got {v!r}')
    seen: set[str] = set()
    zones = []
    for i, item in enumerate(_items(origin, doc, 'zones')):
        where = f'zones[{i}]'
        _check_keys(origin, where, item, _ZONE_KEYS)
        name = _name(origin, where, item, seen)
        where = f'zone {name!r}'
        category = item.get('category')
        if category not in ZONE_CATEGORIES:
            raise _fail(origin, where, f'unknown category {category!r} (known: '
                        f'{", ".join(ZONE_CATEGORIES)})')
        level = item.get('alert_level', ALERT_CLEAR)
        if level not in ZONE_ALERT_LEVELS:
            raise _fail(origin, where, f'alert_level must be one of '
                        f'{", ".join(ZONE_ALERT_LEVELS)}, got {level!r}')
        if 'polygon' not in item:
            raise _fail(origin, where, 'no polygon')
        frame = _frame(origin, where, item, default_frame)
        ring = _ring(origin, where, item['polygon'])
        zones.append(Zone(name, category, level,
                          plan_to_odom(ring, pose) if frame == FRAME_ODOM else ring,
                          frame_id=frame))
    resources = []
    for i, item in enumerate(_items(origin, doc, 'resources')):
        where = f'resources[{i}]'
        _check_keys(origin, where, item, _RESOURCE_KEYS)
        name = _name(origin, where, item, seen)
        where = f'resource {name!r}'
        kind = item.get('kind')
        if not isinstance(kind, str) or not _NAME_RE.match(kind):
            raise _fail(origin, where, f'kind must be a word, got {kind!r}')
        frame = _frame(origin, where, item, default_frame)
        if frame != FRAME_ODOM:
            raise _fail(origin, where, 'resources are static: frame_id must be odom')
        if ('polygon' in item) == ('position' in item):
            raise _fail(origin, where, 'give exactly one of polygon or position')
        if 'polygon' in item:
            area = _ring(origin, where, item['polygon'])
        else:
            pos, radius = item['position'], item.get('radius_m', 0.5)
            if (not isinstance(pos, (list, tuple)) or len(pos) != 2
                    or not all(isinstance(c, (int, float)) and math.isfinite(c) for c in pos)):
                raise _fail(origin, where, f'position must be [x, y], got {pos!r}')
            if not isinstance(radius, (int, float)) or not radius > 0.0:
                raise _fail(origin, where, f'radius_m must be > 0, got {radius!r}')
            area = Point(float(pos[0]), float(pos[1])).buffer(float(radius), quad_segs=8)
        resources.append(ResourceSpec(name, kind, plan_to_odom(area, pose)))
    doors = []
    for i, item in enumerate(_items(origin, doc, 'modifiers')):
        where = f'modifiers[{i}]'
        _check_keys(origin, where, item, _MODIFIER_KEYS)
        name = _name(origin, where, item, seen)
        where = f'modifier {name!r}'
        kind = item.get('kind')
        if kind not in MODIFIER_KINDS:
            raise _fail(origin, where, f'unknown kind {kind!r} (known: '
                        f'{", ".join(MODIFIER_KINDS)};'
                        ' the machine and bucket come from odometry and tracks)')
        if _frame(origin, where, item, default_frame) != FRAME_ODOM:
            raise _fail(origin, where,
                        'door modifiers are fixed to the site: frame_id must be odom')
        if 'polygon' not in item:
            raise _fail(origin, where, 'no polygon')
        z_min, z_max = item.get('z_min_m', -10.0), item.get('z_max_m', 10.0)
        n_min = item.get('closed_min_points', 10)
        if not all(isinstance(z, (int, float)) for z in (z_min, z_max)) or not z_min < z_max:
            raise _fail(origin, where, f'need numbers z_min_m < z_max_m, got {z_min!r}, {z_max!r}')
        if not isinstance(n_min, int) or n_min < 1:
            raise _fail(origin, where, f'closed_min_points must be an integer >= 1, got {n_min!r}')
        doors.append(DoorSpec(name, kind, plan_to_odom(_ring(origin, where, item['polygon']),
                                                       pose), float(z_min),
                              float(z_max), n_min))
    model = SiteModel(tuple(zones), tuple(resources), tuple(doors),
                      bool(derived.get('motion_area', True)), bool(derived.get('pit', False)),
                      origin, pose)
    if not model.zones and not model.derive_motion_area and not model.derive_pit:
        raise _fail(origin, 'zones', 'the zone set is empty (no configured zones and no derived '
                    'motion_area or pit): the geofence would never alert')
    return model


def load_site(path: str | Path) -> SiteModel:
    """Read and validate a zones YAML file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise ZonesFileError(f'{p}: cannot read zones file ({err.strerror})') from err
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ZonesFileError(f'{p}: not valid YAML ({err})') from err
    return parse_site(doc, str(p))


