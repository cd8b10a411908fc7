"""
Scenario files: the scene model's schema, loaded with line-aware validation (pure, no clock).

A scenario is a YAML mapping (site frame: x, y on the ground, z up, metres; angles in degrees in
the file, radians in code). Top-level keys::

    name, description, duration_s, seed            # run
    sensor:   {mount: fixed|machine, x, y, z | height_m, yaw_deg, rpm, range_noise_m,
               max_range_m, return_mode: strongest|dual, miss_probability, min_points_visible}
    ground:   {z, slope_x, slope_y, reflectivity}   # z = z + slope_x x + slope_y y
    pit:      {x, y, size_x, size_y, depth, yaw_deg}             # semi-underground space
    hall:     {x, y, size_x, size_y, height}                    # indoor room (elevator hall)
    elevators: [{id, wall: north|south|east|west, offset, width, depth,
                 doors: [[open_s, close_s]]}]
    statics:  [{kind: cone|post|truck|chair|box, x, y, yaw_deg, size_x, size_y, size_z}]
    ropes:    [[post_index, post_index], ...]                   # rope between two posts
    machine:  {x, y, yaw_deg, cycle: {...}, schedule: [...], motion_area_radius_m}
    workers:  [{id, worker_id, height_m, start_s, loop, path: [steps]}]
    beacons:  {receiver: {x, y, z} (on the upper structure), path_loss_exponent, shadowing_db,
               body_loss_db, interval_s, loss_probability}
    dropouts: [{start_s, duration_s}]                           # LiDAR silent (no packets)

A worker path is a start step ``{x, y[, z][, posture]}`` followed by move steps
``{x, y[, z], speed_mps}`` (0 < speed <= 1.5) and wait steps ``{wait_s[, posture][, face_deg]}``;
posture is standing, crouching or sitting. A point given with ``z`` must lie on the terrain.
Anything unknown, missing or impossible raises :class:`ScenarioError` naming file, line and key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from ros_cw_safety.sim.yamlnodes import Fields, ScenarioError, YNode, compose

SCENARIO_DIR = Path(__file__).resolve().parent.parent / 'scenarios'
POSTURES = ('standing', 'crouching', 'sitting')
MAX_WALK_SPEED_MPS = 1.5
# A backhoe's tracks take about a second to reach travel speed and to stop: no velocity step.
TRAVEL_RAMP_S = 1.0


@dataclass(frozen=True)
class SensorSpec:
    """The VLP-16: where it is mounted and how it scans."""

    mount: str = 'fixed'  # fixed (site frame pose) | machine (pose in the upper-structure frame)
    x: float = 0.0
    y: float = 0.0
    z: float = 1.3  # height above the ground under it (fixed) or above the swing base (machine)
    yaw: float = 0.0  # rad
    rpm: float = 600.0
    range_noise_m: float = 0.03
    max_range_m: float = 100.0
    return_mode: str = 'strongest'
    miss_probability: float = 0.01
    min_points_visible: int = 5


@dataclass(frozen=True)
class GroundSpec:
    """The ground plane ``z = z0 + slope_x x + slope_y y``."""

    z0: float = 0.0
    slope_x: float = 0.0
    slope_y: float = 0.0
    reflectivity: float = 25.0

    def height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray | float:
        """Ground height at (x, y), metres."""
        return self.z0 + self.slope_x * x + self.slope_y * y


@dataclass(frozen=True)
class BoxRegion:
    """A yaw-rotated box on the ground (pit, hall, elevator car)."""

    x: float
    y: float
    size_x: float
    size_y: float
    depth: float  # pit depth below the ground, or room height above it
    yaw: float = 0.0

    def contains_xy(self, x: np.ndarray, y: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """True where (x, y) lies inside the footprint (shrunk by ``margin``)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = np.asarray(x) - self.x, np.asarray(y) - self.y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return (np.abs(lx) <= self.size_x / 2 - margin) & (np.abs(ly) <= self.size_y / 2 - margin)


@dataclass(frozen=True)
class Elevator:
    """An elevator car behind a doorway in one hall wall, with its door schedule."""

    id: str
    wall: str
    offset: float  # doorway centre along the wall from the wall's middle, m
    width: float
    depth: float
    doors: tuple[tuple[float, float], ...]  # (open_s, close_s) windows
    door_time_s: float = 1.5  # time for the door to slide fully open or closed


@dataclass(frozen=True)
class StaticObject:
    """A cone, rope post, parked truck, chair or generic box."""

    object_id: str
    kind: str
    x: float
    y: float
    yaw: float
    size_x: float
    size_y: float
    size_z: float


@dataclass(frozen=True)
class MachineCycle:
    """Dig–swing–dump cycle of the upper structure and the front (boom, arm, bucket)."""

    dig_yaw: float = math.radians(-30.0)  # swing angle (relative to the undercarriage) at dig
    dump_yaw: float = math.radians(80.0)
    period_s: float = 16.0


@dataclass(frozen=True)
class MachinePhase:
    """One schedule entry: ``mode`` until ``until_s`` (travel goes to ``to``)."""

    until_s: float
    mode: str  # dig_cycle | idle | travel
    to: tuple[float, float] | None = None


@dataclass(frozen=True)
class MachineSpec:
    """A backhoe: undercarriage pose, cycle, schedule and front geometry."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    cycle: MachineCycle = field(default_factory=MachineCycle)
    schedule: tuple[MachinePhase, ...] = ()
    boom_m: float = 3.0
    arm_m: float = 1.6
    bucket_m: float = 0.7
    motion_area_radius_m: float = 0.0  # 0: from the front's reach and the tail swing

    @property
    def reach_m(self) -> float:
        """Horizontal reach of the bucket tip from the swing centre at full extension."""
        return 0.5 + self.boom_m + self.arm_m + self.bucket_m


@dataclass(frozen=True)
class PathStep:
    """A move to (x, y) at ``speed_mps``, or a wait of ``wait_s`` in ``posture``."""

    x: float | None = None
    y: float | None = None
    speed_mps: float = 1.0
    wait_s: float = 0.0
    posture: str = 'standing'
    face: float | None = None  # rad


@dataclass(frozen=True)
class WorkerSpec:
    """A person: registry id (beacon) or untagged, body height and waypoint path."""

    object_id: str
    worker_id: str  # '' for an untagged visitor
    height_m: float
    start_s: float
    loop: bool
    path: tuple[PathStep, ...]
    line: int = 0


@dataclass(frozen=True)
class BeaconSpec:
    """BLE iBeacon channel model (receiver antenna on the machine)."""

    receiver: tuple[float, float, float] = (0.0, 0.0, 2.2)  # upper-structure frame (or site)
    tx_power_dbm: float = -63.0
    path_loss_exponent: float = 2.0
    shadowing_db: float = 4.0
    body_loss_db: float = 8.0
    interval_s: float = 1.0
    loss_probability: float = 0.1
    enabled: bool = True


@dataclass(frozen=True)
class Dropout:
    """The LiDAR sends nothing from ``start_s`` for ``duration_s``."""

    start_s: float
    duration_s: float


@dataclass(frozen=True)
class Scenario:
    """A whole validated scenario (see the module docstring for the file schema)."""

    name: str
    description: str
    duration_s: float
    seed: int
    sensor: SensorSpec
    ground: GroundSpec
    pit: BoxRegion | None
    hall: BoxRegion | None
    elevators: tuple[Elevator, ...]
    statics: tuple[StaticObject, ...]
    ropes: tuple[tuple[int, int], ...]
    machine: MachineSpec | None
    workers: tuple[WorkerSpec, ...]
    beacons: BeaconSpec
    dropouts: tuple[Dropout, ...]
    source: str = ''

    def terrain_height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Walkable surface height: ground, or the pit floor inside the pit."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        z = np.asarray(self.ground.height(x, y), dtype=float)
        if self.pit is not None:
            z = np.where(self.pit.contains_xy(x, y), z - self.pit.depth, z)
        return z


# --- loading ---------------------------------------------------------------------------------


def scenario_names() -> list[str]:
    """Names of the scenarios shipped with the package."""
    return sorted(p.stem for p in SCENARIO_DIR.glob('*.yaml'))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a shipped scenario by name, or a scenario YAML file by path."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = SCENARIO_DIR / f'{name_or_path}.yaml'
        if not path.exists():
            raise ScenarioError(f'unknown scenario {name_or_path!r} (shipped: '
                                f'{", ".join(scenario_names())}; or give a .yaml path)')
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        raise ScenarioError(f'{path}: cannot read scenario: {err.strerror}') from err
    return parse_scenario(text, path.name)


def parse_scenario(text: str, source: str = '<scenario>') -> Scenario:
    """Validate scenario YAML text (``source`` names it in error messages)."""
    root = compose(text, source)
    f = Fields(root)
    name = f.string('name')
    description = f.string('description', '')
    duration_s = f.number('duration_s', 60.0, lo=0.0, lo_open=True, unit='s')
    seed = f.integer('seed', 0, lo=0)
    sensor = _sensor(f.mapping('sensor', required=True))
    ground = _ground(f.mapping('ground'))
    pit = _pit(f.mapping('pit'))
    hall = _hall(f.mapping('hall'))
    elevators = tuple(_elevator(n, hall) for n in f.sequence('elevators'))
    statics = tuple(_static(n, i) for i, n in enumerate(f.sequence('statics')))
    ropes = tuple(_rope(n, statics) for n in f.sequence('ropes'))
    mnode = f.mapping('machine')
    machine = _machine(mnode, duration_s) if mnode is not None else None
    beacons = _beacons(f.mapping('beacons'))
    dropouts = tuple(_dropout(n, duration_s) for n in f.sequence('dropouts'))
    wnodes = f.sequence('workers')
    f.done()
    if sensor.mount == 'machine' and machine is None:
        raise root.fail('mount "machine" needs a machine section', key='sensor')
    proto = Scenario(name, description, duration_s, seed, sensor, ground, pit, hall, elevators,
                     statics, ropes, machine, (), beacons, dropouts, source)
    workers = []
    seen: dict[str, int] = {}
    for i, n in enumerate(wnodes):
        w = _worker(n, i, proto)
        if w.object_id in seen:
            first = seen[w.object_id]
            raise n.fail(f'duplicate worker id {w.object_id!r} (first on line {first})', key='id')
        seen[w.object_id] = n.line
        workers.append(w)
    return Scenario(name, description, duration_s, seed, sensor, ground, pit, hall, elevators,
                    statics, ropes, machine, tuple(workers), beacons, dropouts, source)


def _sensor(node: YNode) -> SensorSpec:
    f = Fields(node)
    mount = f.string('mount', choices=('fixed', 'machine'))
    x = f.number('x', 0.0)
    y = f.number('y', 0.0)
    z = f.number('height_m', 1.3, lo=0.1, hi=10.0, unit='m')
    yaw = math.radians(f.number('yaw_deg', 0.0, lo=-360.0, hi=360.0))
    rpm = f.number('rpm', 600.0, lo=300.0, hi=1200.0, unit='rpm')
    noise = f.number('range_noise_m', 0.03, lo=0.0, hi=1.0, unit='m')
    max_range = f.number('max_range_m', 100.0, lo=1.0, hi=200.0, unit='m')
    mode = f.string('return_mode', 'strongest', choices=('strongest', 'dual'))
    miss = f.number('miss_probability', 0.01, lo=0.0, hi=0.9)
    min_pts = f.integer('min_points_visible', 5, lo=1, hi=1000)
    f.done()
    return SensorSpec(mount, x, y, z, yaw, rpm, noise, max_range, mode, miss, min_pts)


def _ground(node: YNode | None) -> GroundSpec:
    if node is None:
        return GroundSpec()
    f = Fields(node)
    g = GroundSpec(f.number('z', 0.0), f.number('slope_x', 0.0, lo=-0.3, hi=0.3),
                   f.number('slope_y', 0.0, lo=-0.3, hi=0.3),
                   f.number('reflectivity', 25.0, lo=1.0, hi=255.0))
    f.done()
    return g


def _pit(node: YNode | None) -> BoxRegion | None:
    if node is None:
        return None
    f = Fields(node)
    b = BoxRegion(f.number('x'), f.number('y'), f.number('size_x', lo=0.3, hi=50.0, unit='m'),
                  f.number('size_y', lo=0.3, hi=50.0, unit='m'),
                  f.number('depth', lo=0.1, hi=10.0, unit='m'),
                  math.radians(f.number('yaw_deg', 0.0)))
    f.done()
    return b


def _hall(node: YNode | None) -> BoxRegion | None:
    if node is None:
        return None
    f = Fields(node)
    b = BoxRegion(f.number('x', 0.0), f.number('y', 0.0),
                  f.number('size_x', lo=2.0, hi=100.0, unit='m'),
                  f.number('size_y', lo=2.0, hi=100.0, unit='m'),
                  f.number('height', 3.0, lo=2.0, hi=20.0, unit='m'))
    f.done()
    return b


def _elevator(node: YNode, hall: BoxRegion | None) -> Elevator:
    f = Fields(node)
    if hall is None:
        raise node.fail('elevators need a hall section')
    eid = f.string('id')
    wall = f.string('wall', choices=('north', 'south', 'east', 'west'))
    wall_len = hall.size_x if wall in ('north', 'south') else hall.size_y
    width = f.number('width', 1.0, lo=0.6, hi=3.0, unit='m')
    offset = f.number('offset', lo=-wall_len / 2 + width / 2, hi=wall_len / 2 - width / 2,
                      unit='m')
    depth = f.number('depth', 1.5, lo=0.8, hi=4.0, unit='m')
    windows = []
    for wn in f.sequence('doors'):
        v = wn.value
        if not (isinstance(v, list) and len(v) == 2 and all(
                isinstance(e.value, (int, float)) and not isinstance(e.value, bool) for e in v)):
            raise wn.fail('expected [open_s, close_s]')
        a, b = float(v[0].value), float(v[1].value)
        if not 0.0 <= a < b:
            raise wn.fail(f'door window must satisfy 0 <= open_s < close_s, got [{a}, {b}]')
        if windows and a < windows[-1][1]:
            raise wn.fail('door windows must be in time order and not overlap')
        windows.append((a, b))
    f.done()
    return Elevator(eid, wall, offset, width, depth, tuple(windows))


STATIC_DEFAULT_SIZE = {
    'cone': (0.38, 0.38, 0.7),
    'post': (0.06, 0.06, 1.0),
    'truck': (6.5, 2.3, 2.8),
    'chair': (0.5, 0.5, 0.45),
    'box': (1.0, 1.0, 1.0),
}


def _static(node: YNode, index: int) -> StaticObject:
    f = Fields(node)
    kind = f.string('kind', choices=tuple(STATIC_DEFAULT_SIZE))
    sx, sy, sz = STATIC_DEFAULT_SIZE[kind]
    obj = StaticObject(
        f.string('id', f'{kind}_{index}'), kind, f.number('x'), f.number('y'),
        math.radians(f.number('yaw_deg', 0.0)),
        f.number('size_x', sx, lo=0.02, hi=30.0, unit='m'),
        f.number('size_y', sy, lo=0.02, hi=30.0, unit='m'),
        f.number('size_z', sz, lo=0.05, hi=10.0, unit='m'))
    f.done()
    return obj


def _rope(node: YNode, statics: tuple[StaticObject, ...]) -> tuple[int, int]:
    v = node.value
    if not (isinstance(v, list) and len(v) == 2 and all(
            isinstance(e.value, int) and not isinstance(e.value, bool) for e in v)):
        raise node.fail('expected [post_index, post_index] (indices into statics)')
    a, b = v[0].value, v[1].value
    for e, i in zip(v, (a, b), strict=True):
        if not (0 <= i < len(statics)) or statics[i].kind != 'post':
            raise e.fail(f'statics[{i}] is not a post')
    return a, b


def _machine(node: YNode, duration_s: float) -> MachineSpec:
    f = Fields(node)
    x, y = f.number('x'), f.number('y')
    yaw = math.radians(f.number('yaw_deg', 0.0))
    cnode = f.mapping('cycle')
    cycle = MachineCycle()
    if cnode is not None:
        c = Fields(cnode)
        cycle = MachineCycle(math.radians(c.number('dig_yaw_deg', -30.0, lo=-180.0, hi=180.0)),
                             math.radians(c.number('dump_yaw_deg', 80.0, lo=-180.0, hi=180.0)),
                             c.number('period_s', 16.0, lo=4.0, hi=300.0, unit='s'))
        c.done()
    phases = []
    last = 0.0
    for pn in f.sequence('schedule'):
        p = Fields(pn)
        until = p.number('until_s', lo=0.0, lo_open=True, unit='s')
        if until <= last:
            raise pn.fail(f'schedule must be in time order (until_s {until} <= {last})',
                          key='until_s')
        mode = p.string('mode', choices=('dig_cycle', 'idle', 'travel'))
        to = p.pair('to', (0.0, 0.0)) if mode == 'travel' else None
        if mode != 'travel' and p.has('to'):
            raise pn.fail('"to" is only for mode travel', key='to')
        if mode == 'travel':
            px, py = phases[-1].to if phases and phases[-1].to else (x, y)
            # travel speed of a small backhoe is at most ~1.5 m/s (5 km/h); the cruise speed is
            # above the mean by the acceleration and braking time
            span = until - last
            ramp = min(TRAVEL_RAMP_S, span / 4)
            speed = math.hypot(to[0] - px, to[1] - py) / (span - ramp)
            if speed > 1.5:
                raise pn.fail(f'travel needs {speed:.2f} m/s, more than a backhoe does (1.5)',
                              key='to')
        p.done()
        phases.append(MachinePhase(until, mode, to))
        last = until
    boom = f.number('boom_m', 3.0, lo=1.0, hi=10.0, unit='m')
    arm = f.number('arm_m', 1.6, lo=0.5, hi=6.0, unit='m')
    bucket = f.number('bucket_m', 0.7, lo=0.2, hi=2.0, unit='m')
    radius = f.number('motion_area_radius_m', 0.0, lo=0.0, hi=30.0, unit='m')
    f.done()
    return MachineSpec(x, y, yaw, cycle, tuple(phases), boom, arm, bucket, radius)


def _beacons(node: YNode | None) -> BeaconSpec:
    if node is None:
        return BeaconSpec()
    f = Fields(node)
    rec = (0.0, 0.0, 2.2)
    rn = f.mapping('receiver')
    if rn is not None:
        r = Fields(rn)
        rec = (r.number('x', 0.0), r.number('y', 0.0), r.number('z', 2.2, lo=0.0, hi=10.0))
        r.done()
    b = BeaconSpec(rec, f.number('tx_power_dbm', -63.0, lo=-100.0, hi=0.0),
                   f.number('path_loss_exponent', 2.0, lo=1.0, hi=6.0),
                   f.number('shadowing_db', 4.0, lo=0.0, hi=20.0),
                   f.number('body_loss_db', 8.0, lo=0.0, hi=40.0),
                   f.number('interval_s', 1.0, lo=0.05, hi=10.0, lo_open=False, unit='s'),
                   f.number('loss_probability', 0.1, lo=0.0, hi=0.95),
                   f.boolean('enabled', True))
    f.done()
    return b


def _dropout(node: YNode, duration_s: float) -> Dropout:
    f = Fields(node)
    start = f.number('start_s', lo=0.0, hi=duration_s, unit='s')
    dur = f.number('duration_s', lo=0.0, lo_open=True, hi=3600.0, unit='s')
    f.done()
    return Dropout(start, dur)


def _worker(node: YNode, index: int, scn: Scenario) -> WorkerSpec:
    f = Fields(node)
    worker_id = f.string('worker_id', '')
    object_id = f.string('id', worker_id or f'visitor_{index}')
    height = f.number('height_m', 1.75, lo=1.6, hi=1.9, unit='m (standing height)')
    start_s = f.number('start_s', 0.0, lo=0.0, hi=scn.duration_s, unit='s')
    loop = f.boolean('loop', False)
    steps_nodes = f.sequence('path', required=True)
    f.done()
    if not steps_nodes:
        raise node.fail('path must have at least a start point', key='path')
    steps = []
    prev: tuple[float, float] | None = None
    for k, sn in enumerate(steps_nodes):
        s = Fields(sn)
        posture = s.string('posture', 'standing', choices=POSTURES)
        face = s.number('face_deg', 0.0) if s.has('face_deg') else None
        if s.has('wait_s'):
            if k == 0:
                raise sn.fail('the first step must be a start point {x, y}', key='wait_s')
            wait = s.number('wait_s', lo=0.0, lo_open=True, hi=3600.0, unit='s')
            s.done()
            steps.append(PathStep(wait_s=wait, posture=posture,
                                  face=math.radians(face) if face is not None else None))
            continue
        x, y = s.number('x'), s.number('y')
        speed = 1.0
        if k > 0:
            speed = s.number('speed_mps', 1.0, lo=0.0, lo_open=True, hi=MAX_WALK_SPEED_MPS,
                             unit='m/s')
        if s.has('z'):
            z = s.number('z')
            surface = float(scn.terrain_height(x, y))
            if z < surface - 0.05:
                raise sn.fail(f'waypoint is {surface - z:.2f} m below the terrain '
                              '(path through the ground)', key='z')
            if z > surface + 0.05:
                raise sn.fail(f'waypoint floats {z - surface:.2f} m above the terrain', key='z')
        s.done()
        _check_walkable(sn, scn, prev, (x, y))
        prev = (x, y)
        steps.append(PathStep(x=x, y=y, speed_mps=speed, posture=posture,
                              face=math.radians(face) if face is not None else None))
    return WorkerSpec(object_id, worker_id, height, start_s, loop, tuple(steps), node.line)


def _check_walkable(node: YNode, scn: Scenario, a: tuple[float, float] | None,
                    b: tuple[float, float]) -> None:
    """Refuse a leg that passes through a solid (truck, box, hall wall) or leaves the hall."""
    if a is None:
        a = b
    n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / 0.05) + 1)
    xs = np.linspace(a[0], b[0], n)
    ys = np.linspace(a[1], b[1], n)
    for obj in scn.statics:
        if obj.kind in ('truck', 'box'):
            region = BoxRegion(obj.x, obj.y, obj.size_x, obj.size_y, obj.size_z, obj.yaw)
            if np.any(region.contains_xy(xs, ys, margin=-0.15)):
                raise node.fail(f'path passes through {obj.kind} {obj.object_id!r}')
    if scn.hall is not None:
        inside = scn.hall.contains_xy(xs, ys, margin=0.15)
        for e in scn.elevators:
            inside |= elevator_car(scn.hall, e).contains_xy(xs, ys, margin=0.1)
            inside |= elevator_doorway(scn.hall, e).contains_xy(xs, ys)
        if not np.all(inside):
            raise node.fail('path leaves the hall (through a wall)')


def elevator_frame(hall: BoxRegion, e: Elevator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(doorway centre on the wall, outward normal, along-wall unit vector) in the site frame."""
    hx, hy = hall.size_x / 2, hall.size_y / 2
    normal = {'north': (0, 1), 'south': (0, -1), 'east': (1, 0), 'west': (-1, 0)}[e.wall]
    # offset runs along +x on the north/south walls, along +y on the east/west walls
    along = np.array([1.0, 0.0]) if e.wall in ('north', 'south') else np.array([0.0, 1.0])
    n = np.array(normal, float)
    centre = np.array([hall.x, hall.y]) + n * (hy if e.wall in ('north', 'south') else hx)
    return centre + along * e.offset, n, along


def elevator_car(hall: BoxRegion, e: Elevator) -> BoxRegion:
    """The car (cab) footprint behind the doorway, beyond the wall."""
    c, n, _ = elevator_frame(hall, e)
    cc = c + n * (e.depth / 2)
    yaw = math.atan2(n[1], n[0])
    return BoxRegion(float(cc[0]), float(cc[1]), e.depth, e.width, hall.depth, yaw)


def elevator_doorway(hall: BoxRegion, e: Elevator) -> BoxRegion:
    """The doorway slot through the wall (0.2 m deep)."""
    c, n, _ = elevator_frame(hall, e)
    yaw = math.atan2(n[1], n[0])
    return BoxRegion(float(c[0]), float(c[1]), 0.6, e.width, 2.1, yaw)


def dump_yaml(data: dict) -> str:
    """YAML text of a plain dict (for tests and examples)."""
    return yaml.safe_dump(data, sort_keys=False)
