"""
The scene model over time (pure): where every body is at sim time ``t`` (seconds).

:class:`Scene` turns a :class:`~ros_cw_safety.sim.scenario.Scenario` into, at any instant, a list
of :class:`Body` (one per ground-truth object, each made of capsules and yaw boxes), the sensor
pose, the machine's state and the BLE receiver's position. The ray caster evaluates the scene at
the start and end of each revolution and interpolates every primitive to each firing's time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from ros_cw_safety.sim.scenario import (
    TRAVEL_RAMP_S,
    BoxRegion,
    MachineSpec,
    Scenario,
    WorkerSpec,
    elevator_car,
    elevator_frame,
)

# Reflectivity (VLP-16 calibrated, 0..100 diffuse, 101..255 retro-reflective) per material.
REFL_CLOTH = 22.0
REFL_VEST = 160.0  # hi-vis vest with retro-reflective stripes
REFL_HELMET = 70.0
REFL_MACHINE = 55.0  # yellow paint
REFL_STEEL = 35.0
REFL_TRUCK = 45.0
REFL_CONE = 120.0
REFL_POST = 40.0
REFL_WALL = 60.0
REFL_DOOR = 90.0  # brushed steel elevator door

STATIC_CLASS = {'cone': 'cone', 'post': 'post', 'truck': 'truck', 'chair': 'chair',
                'box': 'box', 'rope': 'post'}


@dataclass
class Body:
    """One ground-truth object at an instant: truth fields and solid primitives (site frame)."""

    object_id: str
    cls: str  # worker | bucket | machine | truck | cone | post | chair | box | door
    centre: np.ndarray  # (3,) centroid, m
    yaw: float
    size: np.ndarray  # (3,) box size x, y, z, m
    posture: str = ''
    moving: bool = False
    worker_id: str = ''
    present: bool = True
    cap_p0: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cap_p1: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cap_r: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cap_refl: np.ndarray = field(default_factory=lambda: np.zeros(0))
    box_c: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    box_h: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    box_yaw: np.ndarray = field(default_factory=lambda: np.zeros(0))
    box_refl: np.ndarray = field(default_factory=lambda: np.zeros(0))
    feet_z: float = 0.0  # terrain height under a worker
    heading: float = 0.0  # worker's facing direction (beacon in the front pocket)

    def z_range(self) -> tuple[float, float]:
        """(lowest, highest) z of any primitive surface."""
        lo, hi = np.inf, -np.inf
        if len(self.cap_r):
            z = np.concatenate([self.cap_p0[:, 2] - self.cap_r, self.cap_p1[:, 2] - self.cap_r])
            zt = np.concatenate([self.cap_p0[:, 2] + self.cap_r, self.cap_p1[:, 2] + self.cap_r])
            lo, hi = min(lo, float(z.min())), max(hi, float(zt.max()))
        if len(self.box_h):
            lo = min(lo, float((self.box_c[:, 2] - self.box_h[:, 2]).min()))
            hi = max(hi, float((self.box_c[:, 2] + self.box_h[:, 2]).max()))
        return lo, hi

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre, radius) enclosing every primitive."""
        pts = [self.cap_p0, self.cap_p1, self.box_c]
        allp = np.concatenate([p for p in pts if len(p)] or [self.centre[None]])
        c = 0.5 * (allp.min(axis=0) + allp.max(axis=0))
        r = 0.0
        if len(self.cap_r):
            r = max(r, float(np.max(np.linalg.norm(np.concatenate(
                [self.cap_p0, self.cap_p1]) - c, axis=1)) + self.cap_r.max()))
        if len(self.box_h):
            r = max(r, float(np.max(np.linalg.norm(self.box_c - c, axis=1)
                                    + np.linalg.norm(self.box_h, axis=1))))
        return c, r


@dataclass
class MachineState:
    """The backhoe at an instant (site frame)."""

    x: float
    y: float
    z: float
    yaw_undercarriage: float
    swing_yaw: float  # upper structure relative to the undercarriage
    operating: bool
    bucket: np.ndarray  # (3,) bucket centroid
    motion_area_radius_m: float

    @property
    def upper_yaw(self) -> float:
        """Heading of the upper structure in the site frame."""
        return self.yaw_undercarriage + self.swing_yaw

    def to_site(self, local: np.ndarray) -> np.ndarray:
        """Upper-structure frame (origin at the swing centre on the ground) to site frame."""
        c, s = math.cos(self.upper_yaw), math.sin(self.upper_yaw)
        local = np.asarray(local, float)
        return np.array([self.x + c * local[0] - s * local[1],
                         self.y + s * local[0] + c * local[1], self.z + local[2]])


@dataclass
class SceneState:
    """Everything at one instant."""

    t_s: float
    bodies: list[Body]
    sensor: np.ndarray  # (4,) x, y, z, yaw in the site frame
    machine: MachineState | None
    receiver: np.ndarray  # (3,) BLE antenna, site frame


def smoothstep(x: np.ndarray | float) -> np.ndarray | float:
    """C1 ease 0 -> 1 on [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


# --- workers -------------------------------------------------------------------------------


class WorkerMotion:
    """Piecewise timeline of one worker's path: position, heading, posture, speed at time t."""

    def __init__(self, spec: WorkerSpec) -> None:
        self.spec = spec
        seg_t0, seg_t1, p0, p1, posture, face = [], [], [], [], [], []

        def add(t: float, dur: float, a, b, post: str, yaw: float) -> None:
            seg_t0.append(t)
            seg_t1.append(t + dur)
            p0.append(a)
            p1.append(b)
            posture.append(post)
            face.append(yaw)

        t = spec.start_s
        steps = list(spec.path)
        if spec.loop and len(steps) > 1:
            first_move = next((s for s in steps[1:] if s.x is not None), None)
            speed = first_move.speed_mps if first_move else 1.0
            steps.append(type(steps[0])(x=steps[0].x, y=steps[0].y, speed_mps=speed))
        pos = np.array([steps[0].x, steps[0].y])
        heading = steps[0].face if steps[0].face is not None else 0.0
        if spec.loop and steps[0].face is None:
            # Each lap starts where the last one ended: a person keeps facing the way he
            # walked back (or last turned), he does not turn to a default on arrival.
            heading = self._lap_end_heading(steps, heading)
        current_posture = steps[0].posture
        for step in steps[1:]:
            if step.x is None:
                dur = step.wait_s
                current_posture = step.posture
                if step.face is not None:
                    heading = step.face
                add(t, dur, pos, pos, current_posture, heading)
            else:
                target = np.array([step.x, step.y])
                dist = float(np.linalg.norm(target - pos))
                dur = dist / step.speed_mps
                if dist > 1e-9:
                    heading = math.atan2(*(target - pos)[::-1])
                current_posture = 'standing'
                add(t, dur, pos, target, 'walking' if dist > 1e-9 else step.posture, heading)
                pos = target
            t += dur
        self.period = t - spec.start_s
        self.t0 = np.array(seg_t0)
        self.t1 = np.array(seg_t1)
        self.p0 = np.array(p0).reshape(-1, 2)
        self.p1 = np.array(p1).reshape(-1, 2)
        self.posture = posture
        self.face = np.array(face)
        self.start = np.array([steps[0].x, steps[0].y])
        self.start_posture = steps[0].posture
        self.start_face = steps[0].face if steps[0].face is not None else (
            self.face[0] if len(self.face) else 0.0)
        self.end_posture = current_posture if current_posture != 'walking' else 'standing'

    @staticmethod
    def _lap_end_heading(steps: list, heading: float) -> float:
        """Facing at the end of one pass over ``steps`` (its last walk or turn)."""
        pos = np.array([steps[0].x, steps[0].y])
        for step in steps[1:]:
            if step.x is None:
                if step.face is not None:
                    heading = step.face
                continue
            target = np.array([step.x, step.y])
            if float(np.linalg.norm(target - pos)) > 1e-9:
                heading = math.atan2(*(target - pos)[::-1])
            pos = target
        return heading

    def at(self, t: float) -> tuple[bool, np.ndarray, float, str, float]:
        """(present, xy, heading rad, posture, speed m/s) at sim time t."""
        spec = self.spec
        if t < spec.start_s:
            return False, self.start, self.start_face, self.start_posture, 0.0
        if len(self.t0) == 0:
            return True, self.start, self.start_face, self.start_posture, 0.0
        if spec.loop and self.period > 0:
            t = spec.start_s + (t - spec.start_s) % self.period
        if t >= self.t1[-1]:
            post = self.posture[-1]
            return True, self.p1[-1], float(self.face[-1]), (
                self.end_posture if post == 'walking' else post), 0.0
        k = int(np.searchsorted(self.t1, t, side='right'))
        dur = self.t1[k] - self.t0[k]
        a = (t - self.t0[k]) / dur if dur > 0 else 1.0
        xy = self.p0[k] + a * (self.p1[k] - self.p0[k])
        speed = float(np.linalg.norm(self.p1[k] - self.p0[k]) / dur) if dur > 0 else 0.0
        return True, xy, float(self.face[k]), self.posture[k], speed


def person_body(object_id: str, x: float, y: float, z: float, heading: float, posture: str,
                height_m: float, gait_phase: float = 0.0, worker_id: str = '',
                moving: bool = False) -> Body:
    """
    A person-shaped solid: two legs, torso and head as four capsules (site frame).

    Standing height ``height_m`` (1.6–1.9 m), crouching about 1.0 m, sitting on a 0.45 m seat
    about 0.45 + 0.52 ``height_m``. ``gait_phase`` (rad) swings the legs while walking.
    """
    fwd = np.array([math.cos(heading), math.sin(heading), 0.0])
    left = np.array([-math.sin(heading), math.cos(heading), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    base = np.array([x, y, z])

    def p(f: float, lft: float, u: float) -> np.ndarray:
        return base + f * fwd + lft * left + u * up

    if posture == 'crouching':
        legs = [(p(0.10, s * 0.13, 0.09), p(0.32, s * 0.16, 0.42)) for s in (1, -1)]
        torso = (p(0.0, 0.0, 0.42), p(0.14, 0.0, 0.70))
        head = p(0.22, 0.0, 0.88)
        top = 0.99
    elif posture == 'sitting':
        top = 0.45 + 0.5 * height_m  # seat height + sitting height
        legs = [(p(0.45, s * 0.11, 0.08), p(0.05, s * 0.11, 0.50)) for s in (1, -1)]
        torso = (p(0.0, 0.0, 0.63), p(0.0, 0.0, top - 0.40))
        head = p(0.02, 0.0, top - 0.11)
    else:
        swing = 0.28 * math.sin(gait_phase) if posture == 'walking' else 0.0
        legs = [(p(s * swing, s * 0.1, 0.08), p(0.0, s * 0.1, 0.47 * height_m))
                for s in (1, -1)]
        # torso capsule from the hips to the shoulders (0.33 H .. 0.85 H with its radius)
        torso = (p(0.0, 0.0, 0.43 * height_m), p(0.0, 0.0, 0.743 * height_m))
        head = p(0.0, 0.0, height_m - 0.11)
        top = height_m
    p0 = np.array([legs[0][0], legs[1][0], torso[0], head])
    p1 = np.array([legs[0][1], legs[1][1], torso[1], head + 1e-4 * up])
    r = np.array([0.08, 0.08, 0.18, 0.11])
    refl = np.array([REFL_CLOTH, REFL_CLOTH, REFL_VEST, REFL_HELMET])
    size = np.array([0.45, 0.45, top]) if posture != 'sitting' else np.array([0.7, 0.45, top])
    return Body(object_id, 'worker', base + np.array([0, 0, top / 2]), heading, size,
                posture=posture, moving=moving, worker_id=worker_id, cap_p0=p0, cap_p1=p1,
                cap_r=r, cap_refl=refl, feet_z=z, heading=heading)


# --- machine -------------------------------------------------------------------------------

# Front keyframes over one dig-swing-dump cycle: (phase, swing 0..1 from dig to dump,
# boom angle deg, arm angle deg, bucket angle deg), angles from horizontal, absolute.
_CYCLE = np.array([
    [0.00, 0.0, -5.0, -45.0, -60.0],
    [0.25, 0.0, -28.0, -105.0, -170.0],  # dig: boom down, arm pulled in, bucket curled
    [0.50, 1.0, 25.0, -75.0, -150.0],  # swing to the dump point, boom raised
    [0.65, 1.0, 25.0, -35.0, -20.0],  # dump: arm out, bucket open
    [1.00, 0.0, -5.0, -45.0, -60.0],  # swing back
])


def travel_fraction(u: float, ramp: float) -> float:
    """
    Fraction of a travel done at ``u`` (0..1 of its time): a trapezoidal speed profile.

    ``ramp`` is the acceleration (and braking) time as a fraction of the travel time, at most
    a quarter; the cruise speed is the mean speed / (1 - ramp).
    """
    r = min(max(ramp, 1e-9), 0.25)
    v = 1.0 / (1.0 - r)
    u = min(max(u, 0.0), 1.0)
    if u < r:
        return 0.5 * v * u * u / r
    if u > 1.0 - r:
        return 1.0 - 0.5 * v * (1.0 - u) ** 2 / r
    return 0.5 * v * r + v * (u - r)


class MachineModel:
    """Backhoe kinematics: schedule (dig cycle / idle / travel), swing and front."""

    def __init__(self, spec: MachineSpec, scenario: Scenario, duration_s: float) -> None:
        self.spec = spec
        self.scn = scenario
        phases = list(spec.schedule) or []
        if not phases or phases[-1].until_s < duration_s + 3600:
            last_mode = phases[-1].mode if phases else 'dig_cycle'
            fill = 'idle' if last_mode == 'travel' else last_mode
            from ros_cw_safety.sim.scenario import MachinePhase
            phases.append(MachinePhase(float('inf'), fill, None))
        self.phases = phases
        self.radius = spec.motion_area_radius_m or spec.reach_m

    def _cycle_pose(self, cyc_t: float) -> tuple[float, float, float, float]:
        c = self.spec.cycle
        ph = (cyc_t / c.period_s) % 1.0
        k = int(np.searchsorted(_CYCLE[:, 0], ph, side='right')) - 1
        k = min(k, len(_CYCLE) - 2)
        a, b = _CYCLE[k], _CYCLE[k + 1]
        s = float(smoothstep((ph - a[0]) / (b[0] - a[0])))
        v = a[1:] + s * (b[1:] - a[1:])
        swing = c.dig_yaw + v[0] * (c.dump_yaw - c.dig_yaw)
        return swing, math.radians(v[1]), math.radians(v[2]), math.radians(v[3])

    def at(self, t: float) -> tuple[np.ndarray, float, tuple[float, float, float, float], bool]:
        """(xy, undercarriage yaw, (swing, boom, arm, bucket), operating) at time t."""
        xy = np.array([self.spec.x, self.spec.y])
        start = 0.0
        cyc_time = 0.0  # accumulated time spent digging: the front holds its pose otherwise
        operating = True
        for ph in self.phases:
            end = min(ph.until_s, t)
            dt = max(0.0, end - start)
            if ph.mode == 'dig_cycle':
                cyc_time += dt
            elif ph.mode == 'travel' and dt > 0:
                target = np.array(ph.to)
                span = ph.until_s - start
                frac = travel_fraction(dt / span, TRAVEL_RAMP_S / span)
                xy = xy + frac * (target - xy)
            if t < ph.until_s:
                operating = ph.mode != 'idle'
                break
            start = ph.until_s
        return xy, self.spec.yaw, self._cycle_pose(cyc_time), operating

    def state_and_bodies(self, t: float) -> tuple[MachineState, list[Body]]:
        """The machine's state and its two truth bodies (machine, bucket)."""
        xy, yaw_u, (swing, boom, arm, bucket), operating = self.at(t)
        z = float(self.scn.ground.height(xy[0], xy[1]))
        sp = self.spec
        st = MachineState(float(xy[0]), float(xy[1]), z, yaw_u, swing, operating,
                          np.zeros(3), self.radius)
        pivot = np.array([0.5, -0.25, 1.35])
        tip_b = pivot + sp.boom_m * np.array([math.cos(boom), 0, math.sin(boom)])
        tip_a = tip_b + sp.arm_m * np.array([math.cos(arm), 0, math.sin(arm)])
        tip_k = tip_a + (sp.bucket_m - 0.3) * np.array([math.cos(bucket), 0, math.sin(bucket)])
        to = st.to_site
        bucket_c = 0.5 * (to(tip_a) + to(tip_k))
        st.bucket = bucket_c
        uy = st.upper_yaw
        cu, su = math.cos(uy), math.sin(uy)
        # undercarriage (tracks) in its own yaw, upper structure and cab in the swing yaw
        box_c = np.array([
            [st.x, st.y, z + 0.35],
            to(np.array([-0.4, 0.0, 1.2])),
            to(np.array([0.35, 0.5, 2.1])),
        ])
        box_h = np.array([[1.4, 1.1, 0.35], [1.2, 1.05, 0.4], [0.5, 0.45, 0.5]])
        box_yaw = np.array([yaw_u, uy, uy])
        machine = Body('machine', 'machine', np.array([st.x, st.y, z + 1.3]), uy,
                       np.array([2.8, 2.2, 2.6]), moving=operating,
                       cap_p0=np.array([to(pivot), to(tip_b)]),
                       cap_p1=np.array([to(tip_b), to(tip_a)]),
                       cap_r=np.array([0.2, 0.13]), cap_refl=np.array([REFL_MACHINE] * 2),
                       box_c=box_c, box_h=box_h, box_yaw=box_yaw,
                       box_refl=np.array([REFL_STEEL, REFL_MACHINE, REFL_MACHINE]))
        del cu, su
        bucket_body = Body('bucket', 'bucket', bucket_c, uy, np.array([0.8, 0.8, 0.7]),
                           moving=operating, cap_p0=np.array([to(tip_a)]),
                           cap_p1=np.array([to(tip_k)]), cap_r=np.array([0.32]),
                           cap_refl=np.array([REFL_STEEL]))
        return st, [machine, bucket_body]


# --- the scene -----------------------------------------------------------------------------


class Scene:
    """All bodies of a scenario at any instant, plus bodies placed by hand (test bodies)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scn = scenario
        self.workers = [WorkerMotion(w) for w in scenario.workers]
        self.machine = (MachineModel(scenario.machine, scenario, scenario.duration_s)
                        if scenario.machine is not None else None)
        self.static_bodies = [self._static_body(o) for o in scenario.statics]
        self.static_bodies += self._ropes()
        self.extra: list[Body] = []

    def _static_body(self, o) -> Body:
        z = float(self.scn.terrain_height(o.x, o.y))
        size = np.array([o.size_x, o.size_y, o.size_z])
        centre = np.array([o.x, o.y, z + o.size_z / 2])
        cls = STATIC_CLASS[o.kind]
        if o.kind in ('cone', 'post'):
            r = min(o.size_x, o.size_y) / 2
            refl = REFL_CONE if o.kind == 'cone' else REFL_POST
            # a cone is a capsule that narrows nothing: radius of its mid height
            rr = r * (0.6 if o.kind == 'cone' else 1.0)
            return Body(o.object_id, cls, centre, o.yaw, size,
                        cap_p0=np.array([[o.x, o.y, z + rr]]),
                        cap_p1=np.array([[o.x, o.y, z + o.size_z - rr]]), cap_r=np.array([rr]),
                        cap_refl=np.array([refl]))
        if o.kind == 'truck':
            # cab (front 1.8 m, full height) and bed (the rest, 2.3 m high)
            c, s = math.cos(o.yaw), math.sin(o.yaw)
            cab_len = min(1.8, o.size_x / 3)
            off_cab = o.size_x / 2 - cab_len / 2
            off_bed = -cab_len / 2
            bed_len = o.size_x - cab_len
            bed_h = min(2.3, o.size_z)
            box_c = np.array([[o.x + c * off_cab, o.y + s * off_cab, z + o.size_z / 2],
                              [o.x + c * off_bed, o.y + s * off_bed, z + bed_h / 2]])
            box_h = np.array([[cab_len / 2, o.size_y / 2, o.size_z / 2],
                              [bed_len / 2, o.size_y / 2, bed_h / 2]])
            return Body(o.object_id, cls, centre, o.yaw, size, box_c=box_c, box_h=box_h,
                        box_yaw=np.array([o.yaw, o.yaw]), box_refl=np.array([REFL_TRUCK] * 2))
        refl = {'chair': 30.0, 'box': 40.0}[o.kind]
        return Body(o.object_id, cls, centre, o.yaw, size, box_c=centre[None],
                    box_h=size[None] / 2, box_yaw=np.array([o.yaw]), box_refl=np.array([refl]))

    def _ropes(self) -> list[Body]:
        out = []
        for a, b in self.scn.ropes:
            pa, pb = self.scn.statics[a], self.scn.statics[b]
            za = float(self.scn.terrain_height(pa.x, pa.y)) + pa.size_z * 0.9
            zb = float(self.scn.terrain_height(pb.x, pb.y)) + pb.size_z * 0.9
            p0 = np.array([pa.x, pa.y, za])
            p1 = np.array([pb.x, pb.y, zb])
            d = p1 - p0
            out.append(Body(f'rope_{pa.object_id}_{pb.object_id}', 'post', 0.5 * (p0 + p1),
                            math.atan2(d[1], d[0]),
                            np.array([float(np.hypot(d[0], d[1])), 0.02, 0.02]),
                            cap_p0=p0[None], cap_p1=p1[None], cap_r=np.array([0.01]),
                            cap_refl=np.array([REFL_POST])))
        return out

    def door_bodies(self, t: float) -> list[Body]:
        """Two sliding panels per elevator; opening fraction from the door schedule."""
        out = []
        hall = self.scn.hall
        for e in self.scn.elevators:
            f = door_open_fraction(e, t)
            c, n, along = elevator_frame(hall, e)
            yaw = math.atan2(n[1], n[0])
            w = e.width
            cs, hs = [], []
            for side in (1, -1):
                shift = side * (w / 4 + f * w / 2)
                p = c + n * 0.05 + along * shift
                cs.append([p[0], p[1], 1.05])
                hs.append([0.03, w / 4, 1.05])
            moving = 0.0 < f < 1.0
            cc = np.array([c[0] + n[0] * 0.05, c[1] + n[1] * 0.05, 1.05])
            out.append(Body(f'{e.id}_door', 'door', cc, yaw, np.array([0.06, w, 2.1]),
                            posture='', moving=moving, box_c=np.array(cs), box_h=np.array(hs),
                            box_yaw=np.array([yaw, yaw]), box_refl=np.array([REFL_DOOR] * 2)))
        return out

    def state(self, t: float) -> SceneState:
        """The scene at sim time ``t`` seconds."""
        bodies: list[Body] = []
        mstate = None
        if self.machine is not None:
            mstate, mb = self.machine.state_and_bodies(t)
            bodies += mb
        for wm in self.workers:
            present, xy, heading, posture, speed = wm.at(t)
            z = float(self.scn.terrain_height(xy[0], xy[1]))
            # gait: one stride (two steps) per ~1.4 m
            phase = 2 * math.pi * (t * max(speed, 0.0) / 1.4)
            b = person_body(wm.spec.object_id, float(xy[0]), float(xy[1]), z, heading, posture,
                            wm.spec.height_m, phase, wm.spec.worker_id, speed > 0.05)
            b.present = present
            bodies.append(b)
        bodies += self.extra
        bodies += self.static_bodies
        bodies += self.door_bodies(t)
        return SceneState(t, bodies, self.sensor_pose(t, mstate), mstate,
                          self.receiver(mstate))

    def sensor_pose(self, t: float, mstate: MachineState | None) -> np.ndarray:
        """(x, y, z, yaw) of the VLP-16 in the site frame."""
        s = self.scn.sensor
        if s.mount == 'machine' and mstate is not None:
            p = mstate.to_site(np.array([s.x, s.y, s.z]))
            return np.array([p[0], p[1], p[2], mstate.upper_yaw + s.yaw])
        z = float(self.scn.terrain_height(s.x, s.y)) + s.z
        return np.array([s.x, s.y, z, s.yaw])

    def receiver(self, mstate: MachineState | None) -> np.ndarray:
        """BLE receiver antenna position (on the upper structure, or fixed in the site)."""
        r = np.array(self.scn.beacons.receiver, float)
        if mstate is not None:
            return mstate.to_site(r)
        return r

    def in_pit(self, x: float, y: float) -> bool:
        """True when (x, y) lies in the pit's footprint."""
        pit = self.scn.pit
        return bool(pit is not None and pit.contains_xy(np.array(x), np.array(y)))

    def zone(self, body: Body, mstate: MachineState | None) -> tuple[str, bool]:
        """(zone category, in the machine's motion area) of a body's centroid."""
        in_area = False
        if mstate is not None:
            in_area = math.hypot(body.centre[0] - mstate.x,
                                 body.centre[1] - mstate.y) <= mstate.motion_area_radius_m
        if in_area:
            return 'semi_outdoor', True
        if self.in_pit(body.centre[0], body.centre[1]):
            if body.cls == 'worker' and body.centre[2] + body.size[2] / 2 < float(
                    self.scn.ground.height(body.centre[0], body.centre[1])):
                return 'underground', False
            return 'semi_underground', False
        return 'outdoor', False


def door_open_fraction(e, t: float) -> float:
    """0 closed .. 1 fully open, ramping over ``door_time_s`` at each window's ends."""
    for a, b in e.doors:
        if a <= t <= b + e.door_time_s:
            opening = smoothstep((t - a) / e.door_time_s)
            closing = 1.0 - smoothstep((t - b) / e.door_time_s) if t > b else 1.0
            return float(min(opening, closing))
    return 0.0


def hall_box(hall: BoxRegion) -> tuple[np.ndarray, np.ndarray]:
    """(centre, half) of the hall's inner volume (floor at z 0)."""
    return (np.array([hall.x, hall.y, hall.depth / 2]),
            np.array([hall.size_x / 2, hall.size_y / 2, hall.depth / 2]))


def car_box(hall: BoxRegion, e) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre, half, yaw) of an elevator car's inner volume (2.4 m high)."""
    car = elevator_car(hall, e)
    return np.array([car.x, car.y, 1.2]), np.array([car.size_x / 2, car.size_y / 2, 1.2]), car.yaw
