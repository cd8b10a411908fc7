"""
The simulator core (pure: no sockets, no clock): scenario -> revolutions, packets, beacons, truth.

Time: sim time ``t`` seconds since the start; host time ``t0_ns + t * 1e9``. Revolution ``n``
covers the firing sequences whose rotor azimuth lies in turn ``n`` (azimuth 0 at ``n * 60/rpm``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from ros_cw_safety import contract as c
from ros_cw_safety import points as P
from ros_cw_safety.rosenv import config_dir
from ros_cw_safety.sim import beacons as B
from ros_cw_safety.sim import lidar as L
from ros_cw_safety.sim import truth as T
from ros_cw_safety.sim.scenario import Scenario
from ros_cw_safety.sim.scene import Body, Scene, SceneState, person_body
from ros_cw_safety.sim.yamlnodes import ScenarioError
from ros_cw_safety.velodyne import encoder as E
from ros_cw_safety.velodyne import vlp16

CLASS_LABEL = {
    'worker': P.LABEL_WORKER, 'bucket': P.LABEL_BUCKET, 'machine': P.LABEL_VEHICLE,
    'truck': P.LABEL_VEHICLE, 'cone': P.LABEL_STATIC, 'post': P.LABEL_STATIC,
    'chair': P.LABEL_STATIC, 'box': P.LABEL_STATIC, 'door': P.LABEL_STATIC,
}
TRUTH_OBJECT_CLASSES = set(CLASS_LABEL)


@dataclass
class Revolution:
    """
    One simulated revolution.

    ``points``: POINT_DTYPE (N,), sensor frame ``velodyne`` at each firing's time (no motion
    compensation, like the real sensor), ``time`` relative to ``stamp_ns``. ``object_index``
    (N,) int32: index into ``truth['objects']``, -1 for ground / pit / walls / ropes.
    ``labels`` (N,) uint8: points.LABEL_* of the hit (ground, worker, bucket, vehicle, static).
    """

    index: int
    stamp_ns: int
    points: np.ndarray
    object_index: np.ndarray
    labels: np.ndarray
    truth: dict
    lidar_active: bool
    # per firing sequence, for the packet encoder (S, 16): strongest (and last in dual mode)
    seq: np.ndarray = field(repr=False, default=None)
    azimuth_rad: np.ndarray = field(repr=False, default=None)
    strong_m: np.ndarray = field(repr=False, default=None)
    strong_refl: np.ndarray = field(repr=False, default=None)
    last_m: np.ndarray | None = field(repr=False, default=None)
    last_refl: np.ndarray | None = field(repr=False, default=None)


class Simulator:
    """
    A scenario's scene + VLP-16 + iBeacons; deterministic for a given ``seed``.

    ``Simulator(scenario, seed=None, t0_ns=0)``; ``revolution(t_s)`` gives the revolution that
    contains sim time ``t_s``; ``revolution_index(n)`` the n-th.
    """

    def __init__(self, scenario: Scenario, seed: int | None = None, t0_ns: int = 0,
                 registry: str | Path | None = None) -> None:
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else int(seed)
        self.t0_ns = int(t0_ns)
        self.scene = Scene(scenario)
        self.sensor = L.Vlp16Model(scenario.sensor)
        self.caster = L.RayCaster(scenario)
        self.dual = scenario.sensor.return_mode == 'dual'
        reg_path = Path(registry) if registry else config_dir() / 'workers.yaml'
        # every tag a worker carries (the registry may list several), and his first one
        self.worker_tags = B.load_worker_tags(reg_path)
        self.tags = {w: tags[0] for w, tags in self.worker_tags.items()}
        for w in scenario.workers:
            if w.worker_id and w.worker_id not in self.tags:
                raise ScenarioError(
                    f'{scenario.source}:{w.line}: workers[{w.object_id}].worker_id: '
                    f'{w.worker_id!r} is not in the worker registry {reg_path} '
                    f'(known: {", ".join(sorted(self.tags))})')
        self.beacon_of = {w.object_id: self.tags[w.worker_id].beacon
                          for w in scenario.workers if w.worker_id}

    # --- time ---------------------------------------------------------------------------

    @property
    def revolution_s(self) -> float:
        """Duration of one revolution at the scenario's rpm."""
        return self.sensor.rev_s

    def n_revolutions(self, duration_s: float | None = None) -> int:
        """Revolutions in ``duration_s`` (default: the scenario's duration)."""
        d = self.scenario.duration_s if duration_s is None else duration_s
        return max(1, int(math.floor(d / self.revolution_s + 1e-9)))

    def stamp_ns(self, t_s: float) -> int:
        """Host ns of sim time ``t_s``."""
        return self.t0_ns + int(round(t_s * 1e9))

    def in_dropout(self, t_s: float | np.ndarray) -> np.ndarray:
        """True where the LiDAR is silent at sim time ``t_s``."""
        t = np.asarray(t_s, float)
        out = np.zeros(t.shape, bool)
        for d in self.scenario.dropouts:
            out |= (t >= d.start_s) & (t < d.start_s + d.duration_s)
        return out

    # --- test bodies --------------------------------------------------------------------

    def add_test_body(self, x: float, y: float, posture: str = 'standing',
                      height_m: float = 1.75, object_id: str = 'test_body',
                      yaw: float = 0.0) -> str:
        """Place a still person-shaped test body (standing / crouching / sitting) at (x, y)."""
        if posture not in ('standing', 'crouching', 'sitting'):
            raise ValueError(f'posture must be standing, crouching or sitting, got {posture!r}')
        z = float(self.scenario.terrain_height(x, y))
        self.scene.extra.append(person_body(object_id, x, y, z, yaw, posture, height_m))
        return object_id

    def clear_test_bodies(self) -> None:
        """Remove every body placed with :meth:`add_test_body`."""
        self.scene.extra.clear()

    # --- revolutions --------------------------------------------------------------------

    def revolution(self, t_s: float) -> Revolution:
        """The revolution containing sim time ``t_s``."""
        return self.revolution_index(int(math.floor(t_s / self.revolution_s + 1e-9)))

    def revolution_index(self, n: int) -> Revolution:
        """Revolution ``n`` (0-based): cast, noise, points, labels and truth."""
        j0, j1 = self.sensor.revolution_sequences(n)
        dt = vlp16.FIRING_SEQUENCE_S
        ta, tb = j0 * dt, j1 * dt
        sa, sb = self.scene.state(ta), self.scene.state(tb)
        f = self.sensor.firings(j0, j1)
        rng = np.random.default_rng([self.seed, n])
        t, refl, body, pose, o, d = self.caster.cast(f, sa, sb, sa.sensor, sb.sensor)
        r1, i1, b1 = L.sensor_effects(t, refl, body, o, d, self.scenario.sensor, rng)
        shape = (len(f.seq), 16)
        last_m = last_refl = None
        if self.dual:
            f2 = self.sensor.firings(j0, j1, L.DUAL_OFFSET_RAD)
            t2, refl2, body2, _, o2, d2 = self.caster.cast(f2, sa, sb, sa.sensor, sb.sensor)
            r2, i2, b2 = L.sensor_effects(t2, refl2, body2, o2, d2, self.scenario.sensor, rng)
            two = (r1 > 0) & (r2 > 0) & (np.abs(r1 - r2) > L.DUAL_MIN_SEPARATION_M)
            # strongest: higher reflectivity; last: farther; if the strongest is the last, the
            # other block carries the second strongest (VLP-16 manual 9.3.2)
            strong_is_1 = i1 >= i2
            far_is_1 = r1 >= r2
            s_m = np.where(two & ~strong_is_1, r2, r1)
            s_i = np.where(two & ~strong_is_1, i2, i1)
            s_b = np.where(two & ~strong_is_1, b2, b1)
            l_m = np.where(two & ~far_is_1, r2, r1)
            l_i = np.where(two & ~far_is_1, i2, i1)
            l_b = np.where(two & ~far_is_1, b2, b1)
            same = two & (strong_is_1 == far_is_1)
            # strongest == last: the strongest block gets the other (second strongest) return
            s_m = np.where(same, np.where(strong_is_1, r2, r1), s_m)
            s_i = np.where(same, np.where(strong_is_1, i2, i1), s_i)
            s_b = np.where(same, np.where(strong_is_1, b2, b1), s_b)
            last_m, last_refl = l_m.reshape(shape), l_i.reshape(shape)
            strong_m, strong_refl, strong_b = s_m, s_i, s_b
            extra = two  # the last block holds a distinct point
        else:
            strong_m, strong_refl, strong_b = r1, i1, b1
            extra = np.zeros(len(r1), bool)
            l_m = l_i = l_b = None
        active = not bool(self.in_dropout(ta)) and not bool(self.in_dropout(tb))
        stamp = self.stamp_ns(ta)
        # points in the sensor frame at each firing's time: r * dir + laser offset
        dirs = f.dir_local.reshape(-1, 3)
        offs = f.origin_local.reshape(-1, 3)
        rings = np.broadcast_to(vlp16.LASER_RING, shape).reshape(-1)
        times = (f.t_s - ta).reshape(-1)
        parts = [(strong_m, strong_refl, strong_b, strong_m > 0,
                  P.RETURN_LAST if False else P.RETURN_STRONGEST)]
        if self.dual:
            parts = [(strong_m, strong_refl, strong_b, strong_m > 0, P.RETURN_STRONGEST),
                     (l_m, l_i, l_b, extra & (l_m > 0), P.RETURN_LAST)]
        # truth objects (state at the revolution start) and the body -> object map
        objects, body_to_obj = self._truth_objects(sa, b1 if not self.dual else strong_b)
        pts_list, obj_list, lab_list = [], [], []
        if active:
            for rng_m, inten, bod, keep, rtype in parts:
                k = np.flatnonzero(keep)
                pts = np.zeros(len(k), P.POINT_DTYPE)
                xyz = rng_m[k, None] * dirs[k] + offs[k]
                pts['x'], pts['y'], pts['z'] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
                pts['intensity'] = inten[k]
                pts['ring'] = rings[k]
                pts['return_type'] = rtype
                pts['time'] = times[k]
                pts_list.append(pts)
                oi = body_to_obj[bod[k] + 2]
                obj_list.append(oi)
                lab_list.append(self._labels(bod[k], sa))
        else:
            for o_ in objects:
                o_['n_points'] = 0
                o_['visible'] = False
        record = {
            'stamp_ns': stamp, 'revolution': n, 'lidar_active': active,
            'sensor_pose': T.sensor_pose_record(sa.sensor),
            'machine': T.machine_record(sa.machine), 'objects': objects,
        }
        def cat(xs: list, dt_) -> np.ndarray:
            return np.concatenate(xs) if xs else np.zeros(0, dt_)

        return Revolution(n, stamp, cat(pts_list, P.POINT_DTYPE), cat(obj_list, np.int32),
                          cat(lab_list, np.uint8), record, active, f.seq, f.azimuth_rad[:, 0],
                          strong_m.reshape(shape), strong_refl.reshape(shape), last_m, last_refl)

    def scene_truth(self, n: int) -> dict:
        """Truth record of revolution ``n`` without casting (n_points 0, visible false)."""
        j0, _ = self.sensor.revolution_sequences(n)
        ta = j0 * vlp16.FIRING_SEQUENCE_S
        sa = self.scene.state(ta)
        objects, _ = self._truth_objects(sa, np.zeros(0, np.int32))
        return {'stamp_ns': self.stamp_ns(ta), 'revolution': n,
                'lidar_active': not bool(self.in_dropout(ta)),
                'sensor_pose': T.sensor_pose_record(sa.sensor),
                'machine': T.machine_record(sa.machine), 'objects': objects}

    def _labels(self, bod: np.ndarray, state: SceneState) -> np.ndarray:
        lut = np.array([P.LABEL_UNKNOWN, P.LABEL_GROUND] + [
            CLASS_LABEL.get(b.cls, P.LABEL_STATIC) for b in state.bodies], np.uint8)
        return lut[bod + 2]

    def _truth_objects(self, state: SceneState, bodies_hit: np.ndarray) -> tuple[list, np.ndarray]:
        counts = np.bincount(bodies_hit[bodies_hit >= 0], minlength=len(state.bodies))
        objects = []
        body_to_obj = np.full(len(state.bodies) + 2, -1, np.int32)
        min_pts = self.scenario.sensor.min_points_visible
        for i, b in enumerate(state.bodies):
            if not b.present or b.object_id.startswith('rope_'):
                continue
            # the motion area is about people; other objects get their space category only
            zone, in_area = self.scene.zone(b, state.machine if b.cls == 'worker' else None)
            beacon = self.beacon_of.get(b.object_id, '')
            body_to_obj[i + 2] = len(objects)
            objects.append(T.object_record(b, zone, in_area, beacon, int(counts[i]), min_pts))
        return objects, body_to_obj

    # --- packets ------------------------------------------------------------------------

    def packets_for(self, rev: Revolution, carry: PacketCarry) -> tuple[np.ndarray, np.ndarray]:
        """
        (packets (P, 1206) uint8, first-firing sim time of each packet (P,)).

        Packets are cut from the continuous stream of firing sequences, so one may straddle two
        revolutions: ``carry`` holds the sequences left over from the previous call. Packets
        whose first firing falls in a LiDAR dropout are not produced.
        """
        carry.append(rev)
        per = vlp16.BLOCKS_PER_PACKET * (1 if self.dual else 2)
        n_pkts = len(carry.seq) // per
        use = n_pkts * per
        seq, az = carry.seq[:use], carry.az[:use]
        sm, si = carry.strong_m[:use], carry.strong_refl[:use]
        az_c = E.azimuth_cdeg(az)
        if self.dual:
            lm, li = carry.last_m[:use], carry.last_refl[:use]
            fields = E.blocks_dual(az_c, E.distance_units(lm), li, E.distance_units(sm), si)
            mode = vlp16.RETURN_MODE_DUAL
        else:
            fields = E.blocks_single(az_c, E.distance_units(sm), si)
            mode = vlp16.RETURN_MODE_STRONGEST
        t_first = seq[::per] * vlp16.FIRING_SEQUENCE_S
        stamps_ns = self.t0_ns + np.rint(t_first * 1e9).astype(np.int64)
        pk = E.encode_packets(*fields, E.us_past_hour(stamps_ns), mode)
        carry.drop(use)
        keep = ~self.in_dropout(t_first)
        return pk[keep], t_first[keep]

    # --- beacons ------------------------------------------------------------------------

    def advertisements(self, t_a: float, t_b: float) -> list[dict]:
        """IBeacon advertisements heard in sim time [t_a, t_b), time-ordered."""
        spec = self.scenario.beacons
        if not spec.enabled:
            return []
        out = []
        for idx, wm in enumerate(self.scene.workers):
            w = wm.spec
            if not w.worker_id:
                continue
            for tag in self.worker_tags[w.worker_id]:
                out += self._tag_adverts(idx, wm, tag, t_a, t_b)
        out.sort(key=lambda a: a['stamp_ns'])
        return out

    def _tag_adverts(self, idx: int, wm, tag: B.Tag, t_a: float,  # noqa: ANN001 - WorkerMotion
                     t_b: float) -> list[dict]:
        """The advertisements of one of worker ``idx``'s tags heard in [t_a, t_b)."""
        spec = self.scenario.beacons
        w = wm.spec
        tx = tag.tx_power_dbm if tag.tx_power_dbm is not None else spec.tx_power_dbm
        out = []
        # the first tag's noise draws as with one tag per worker
        extra = [tag.index] if tag.index else []
        for t in B.advert_times(idx, t_a, t_b, spec, self.seed, tag.index):
            present, xy, heading, posture, _ = wm.at(float(t))
            if not present:
                continue
            txy = B.pocket_xy(xy, heading, tag.pocket)
            z = float(self.scenario.terrain_height(xy[0], xy[1]))
            pocket = np.array([txy[0], txy[1], z + (0.6 if posture in (
                'crouching', 'sitting') else 1.15 * w.height_m / 1.75)])
            rx = self._receiver_at(float(t))
            dist = float(np.linalg.norm(pocket - rx))
            blk = B.blocking(B.tag_facing(heading, tag.pocket), pocket[:2], rx[:2])
            rng = np.random.default_rng([self.seed, 104729, idx, int(round(t * 1e6))] + extra)
            rssi = float(B.rssi_model(np.array([dist]), tx, spec, np.array([blk]), rng)[0])
            if rssi < B.SENSITIVITY_DBM:
                continue
            out.append({
                'stamp_ns': self.stamp_ns(float(t)), 'address': tag.address,
                'rssi': int(round(rssi)), 'tx_power': int(round(tx)),
                'manufacturer_data': {str(B.APPLE_COMPANY_ID): tag.payload_hex(round(tx))},
            })
        return out

    def _receiver_at(self, t: float) -> np.ndarray:
        m = None
        if self.scene.machine is not None:
            m, _ = self.scene.machine.state_and_bodies(t)
        return self.scene.receiver(m)


class PacketCarry:
    """Firing sequences not yet packed (a packet can straddle two revolutions)."""

    def __init__(self) -> None:
        self.seq = np.zeros(0, np.int64)
        self.az = np.zeros(0)
        self.strong_m = np.zeros((0, 16))
        self.strong_refl = np.zeros((0, 16), np.uint8)
        self.last_m = np.zeros((0, 16))
        self.last_refl = np.zeros((0, 16), np.uint8)

    def append(self, rev: Revolution) -> None:
        """Queue a revolution's firings."""
        self.seq = np.concatenate([self.seq, rev.seq])
        self.az = np.concatenate([self.az, rev.azimuth_rad])
        self.strong_m = np.concatenate([self.strong_m, rev.strong_m])
        self.strong_refl = np.concatenate([self.strong_refl, rev.strong_refl])
        if rev.last_m is not None:
            self.last_m = np.concatenate([self.last_m, rev.last_m])
            self.last_refl = np.concatenate([self.last_refl, rev.last_refl])

    def drop(self, n: int) -> None:
        """Forget the first ``n`` sequences (packed)."""
        self.seq, self.az = self.seq[n:], self.az[n:]
        self.strong_m, self.strong_refl = self.strong_m[n:], self.strong_refl[n:]
        self.last_m, self.last_refl = self.last_m[n:], self.last_refl[n:]


# Truth "waiting for the elevator": standing still in front of an elevator door (on the hall
# side, at most WAITING_DEPTH_M from the wall, at most WAITING_SIDE_M beyond the door's edges)
# for at least WAITING_MIN_S -- the geofence's waiting rule (zones.framework) in site terms.
WAITING_DEPTH_M = 2.0
WAITING_SIDE_M = 0.7
WAITING_MIN_S = 2.0


class EventTracker:
    """
    Derives truth events (motion-area entries, activities, doors) from revolution records.

    Activity kinds are the contract's (``contract.ACTIVITY_*``), the geofence's names.
    """

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        self.in_area: dict[str, bool] = {}
        self.open: dict[tuple[str, str], dict] = {}
        self.door_state: dict[str, str] = {}
        self.in_car: dict[str, str] = {}
        self.dropouts_done: set[int] = set()

    def _start(self, kind: str, agent: str, subject: str, state: str, stamp: int) -> None:
        self.open[(kind, agent)] = {'event': 'activity', 'kind': kind, 'agent_id': agent,
                                    'subject': subject, 'state': state, 'start_ns': stamp,
                                    'end_ns': None}

    def _end(self, kind: str, agent: str, stamp: int) -> dict | None:
        ev = self.open.pop((kind, agent), None)
        if ev is not None:
            ev['end_ns'] = stamp
        return ev

    def update(self, rec: dict) -> list[dict]:
        """Events that start or end at this revolution (closed activities carry end_ns)."""
        out: list[dict] = []
        stamp = rec['stamp_ns']
        sim = self.sim
        for k, d in enumerate(sim.scenario.dropouts):
            if k not in self.dropouts_done and stamp >= sim.stamp_ns(d.start_s) - int(
                    sim.revolution_s * 1e9):
                self.dropouts_done.add(k)
                out.append({'event': 'lidar_dropout', 'start_ns': sim.stamp_ns(d.start_s),
                            'end_ns': sim.stamp_ns(d.start_s + d.duration_s)})
        m = rec['machine']
        hall = sim.scenario.hall
        for o in rec['objects']:
            oid = o['object_id']
            if o['class'] == 'door':
                state = 'opened' if self._door_open(oid, stamp) else 'closed'
                if self.door_state.get(oid, 'closed') != state:
                    out.append({'event': 'activity', 'kind': c.ACTIVITY_DOOR, 'agent_id': oid,
                                'subject': oid[:-5], 'state': state, 'start_ns': stamp,
                                'end_ns': None})
                    self.door_state[oid] = state
                continue
            if o['class'] != 'worker':
                continue
            was = self.in_area.get(oid, False)
            now = o['in_motion_area']
            if now != was:
                out.append({'event': 'motion_area_entry' if now else 'motion_area_exit',
                            'object_id': oid, 'worker_id': o['worker_id'], 'stamp_ns': stamp})
                self.in_area[oid] = now
            near = now and m is not None and m['operating']
            if near and (c.ACTIVITY_NEAR_MACHINE, oid) not in self.open:
                self._start(c.ACTIVITY_NEAR_MACHINE, oid, 'machine', 'alerted', stamp)
            elif not near:
                ev = self._end(c.ACTIVITY_NEAR_MACHINE, oid, stamp)
                if ev:
                    out.append(ev)
            door = ''
            if o['posture'] == 'standing' and not o['moving']:
                door = self._waiting_at(o['x_m'], o['y_m'])
            for kind, subject in ((c.ACTIVITY_SITTING, 'seat' if o['posture'] == 'sitting'
                                   else ''), (c.ACTIVITY_WAITING_ELEVATOR, door)):
                ev_open = self.open.get((kind, oid))
                if ev_open is not None and ev_open['subject'] != subject:
                    ev = self._end(kind, oid, stamp)  # ended, or moved to another door
                    if ev and self._long_enough(ev):
                        out.append(ev)
                    ev_open = None
                if subject and ev_open is None:
                    self._start(kind, oid, subject, kind, stamp)
            if hall is not None:
                car = self._car_of(o['x_m'], o['y_m'])
                if oid not in self.in_car:  # first seen: arriving inside a car is no boarding
                    self.in_car[oid] = car
                prev = self.in_car[oid]
                if car != prev:
                    if car:
                        out.append({'event': 'activity', 'kind': c.ACTIVITY_ELEVATOR_GET_ON_OFF,
                                    'agent_id': oid, 'subject': car, 'state': 'on',
                                    'start_ns': stamp, 'end_ns': stamp})
                    if prev:
                        out.append({'event': 'activity', 'kind': c.ACTIVITY_ELEVATOR_GET_ON_OFF,
                                    'agent_id': oid, 'subject': prev, 'state': 'off',
                                    'start_ns': stamp, 'end_ns': stamp})
                    self.in_car[oid] = car
        return out

    @staticmethod
    def _long_enough(ev: dict) -> bool:
        if ev['kind'] != c.ACTIVITY_WAITING_ELEVATOR:
            return True
        return (ev['end_ns'] - ev['start_ns']) * 1e-9 >= WAITING_MIN_S

    def _waiting_at(self, x: float, y: float) -> str:
        """The elevator whose door (x, y) stands in front of, or ''."""
        from ros_cw_safety.sim.scenario import elevator_frame
        hall = self.sim.scenario.hall
        if hall is None:
            return ''
        for e in self.sim.scenario.elevators:
            centre, n, along = elevator_frame(hall, e)
            d = np.array([x, y]) - centre
            depth = -float(d @ n)  # into the hall from the wall
            side = abs(float(d @ along))
            if 0.0 <= depth <= WAITING_DEPTH_M and side <= e.width / 2 + WAITING_SIDE_M:
                return e.id
        return ''

    def _door_open(self, door_id: str, stamp: int) -> bool:
        from ros_cw_safety.sim.scene import door_open_fraction
        t = (stamp - self.sim.t0_ns) / 1e9
        for e in self.sim.scenario.elevators:
            if f'{e.id}_door' == door_id:
                return door_open_fraction(e, t) > 0.5
        return False

    def _car_of(self, x: float, y: float) -> str:
        from ros_cw_safety.sim.scenario import elevator_car
        hall = self.sim.scenario.hall
        for e in self.sim.scenario.elevators:
            if elevator_car(hall, e).contains_xy(np.array(x), np.array(y)):
                return e.id
        return ''

    def finish(self, stamp: int) -> list[dict]:
        """Close every open activity at the end of the run."""
        out = []
        for key in list(self.open):
            ev = self._end(*key, stamp)
            if ev and self._long_enough(ev):
                out.append(ev)
        return out


__all__ = ['Simulator', 'Revolution', 'PacketCarry', 'EventTracker', 'Body']
