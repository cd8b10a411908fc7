"""
ISO 16001-style detection-zone map, computed in-process (no ROS).

A test body (a standing person, and one crouching to about 1.0 m) is placed on a polar grid
around the machine (1 m rings x 15° radial lines, bearings relative to the upper structure's
forward direction, centred on the swing centre; around the sensor when the scenario has no
machine). For each grid point the simulator's pure API renders ``revolutions`` revolutions with
the scenario's own machine and static objects (so the machine's own shadow and the truck's show)
but without the scenario's workers, and the extraction core processes them, configured as the
eval's graph configures the extraction node for this scenario (sensor height, on-machine mount,
background mode: :func:`ros_cw_safety.evaluation.runner.scenario_parameters`), after
``warmup`` revolutions of the empty scene (so its background is learned without the bodies;
for a fixed scanner by default whole dig cycles lasting longer than the static map's
``static_after_s``, so site structure and the machine's tracks are background as in the
running graph, while the machine stands at the test in the pose it has at ``t_s``);
the point counts as detected when a worker candidate lies within ``match_radius_m`` of the
body in at least ``required_rate`` of the revolutions (ISO 16001: 9 of 10).

To keep this affordable on a shared CPU, bodies that can neither shadow nor merge with each
other are placed together (one ring at a time, grouped by their bearing and distance as seen
from the sensor), each group with a fresh extractor.
Grid points inside the machine (upper structure, boom/arm line, bucket) or a static object, or
outside the room of an indoor scenario, are not testable and marked as such. Per grid point
the mean number of simulated points on the body is kept too (``points``), and each grid point
gets a ``status``:

- ``detected``: found in at least ``required_rate`` of the revolutions;
- ``partial`` / ``missed``: in sight, found in some / none of the revolutions: a software
  miss (the extraction did not take the body for a worker). ``found_as`` tells what the
  extraction made of it (the most frequent non-worker candidate class within
  ``match_radius_m``, ``none`` when no candidate was there);
- ``occluded``: out of sight in the scene, in sight once the site's static objects and its
  terrain (the pit) are taken away: a truck, cabin or stack hides it, or it stands in the pit
  below the ground line (the site's shadow, not the system's);
- ``blind``: out of sight even then: the machine itself (cab roof, upper structure, boom, arm)
  hides it, or it lies below the lowest laser near a high mount. This is the machine's own
  shadow, which the ISO 16001-style target leaves out.

"In sight" is geometric, by the lasers that reach the body: the body is rendered alone on
level ground from the same sensor pose (the ISO 16001 test area: the test body standing on
the test surface, nothing between it and the sensor; ``open_points``); it is in sight when at
least ``UNSEEN_POINTS`` points and at least ``SIGHT_SHARE`` of those open-field points land on
it (``visible_share``), and at least ``SIGHT_SHARE`` of its height lies between the lowest
and the highest laser at its range (:func:`fov_share`: near a high mount only a head reaches
above the lowest laser, the sensor's own blind zone). ISO 16001 tests on an empty, level test
area, so what hides the body there is the machine alone; a body more than half hidden is not
counted either way, and ``visible_share`` is kept so that the map can be recounted with
another share.

:func:`summary` turns that into the share detected within a target radius, outside the
machine's own shadow, and the list of software misses.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np
from ros_cw_safety import contract as c
from ros_cw_safety.errors import CwSafetyError

BODIES = {'standing': ('standing', 1.75), 'crouching': ('crouching', 1.75)}
UNSEEN_POINTS = 5  # fewer simulated points on the body than this: out of the sensor's sight
SIGHT_SHARE = 0.5  # in sight: at least this share of the points the body gets in the open
DETECTED, PARTIAL, MISSED = 'detected', 'partial', 'missed'
BLIND, OCCLUDED = 'blind', 'occluded'  # out of sight: the machine's own shadow / a site object's
TARGET_M = {'standing': 15.0, 'crouching': 10.0}  # issue 8: ISO 16001-style target radii


class DetectionZoneError(CwSafetyError):
    """The detection-zone map cannot be computed (simulator or extraction not available)."""


def _extraction_config(parameters: Mapping[str, Any] | None) -> Any:
    from ros_cw_safety.config import from_mapping
    from ros_cw_safety.extraction import config as X

    default = X.ExtractionConfig()
    sections = {f.name for f in dataclasses.fields(X.ExtractionConfig)}
    kwargs = {}
    for name, value in dict(parameters or {}).items():
        if name in sections and isinstance(value, Mapping):
            cls = type(getattr(default, name))
            kwargs[name] = from_mapping(cls, dict(value), f'extraction.{name}.')
    return X.ExtractionConfig(**kwargs)


BOOM_HALF_WIDTH_M = 0.2  # the simulator's boom capsule radius (the arm's is 0.13 m)


def _blocked(truth_objects: Sequence[dict], x: float, y: float, margin: float = 0.4,
             machine: Mapping[str, Any] | None = None) -> bool:
    """
    True when a body at (x, y) would stand in the machine, its bucket or a static object.

    ``margin`` around each box; with the revolution's ``machine`` truth also within
    ``BOOM_HALF_WIDTH_M`` + ``margin`` of the boom/arm line from the swing centre to the bucket
    (in plan: in the dig pose the boom is below head height along most of its length).
    """
    for o in truth_objects:
        if o.get('class') not in ('machine', 'bucket', 'truck', 'cone', 'post', 'chair', 'box'):
            continue
        dx, dy = x - o['x_m'], y - o['y_m']
        cy, sy = math.cos(o.get('yaw_rad', 0.0)), math.sin(o.get('yaw_rad', 0.0))
        lx, ly = cy * dx + sy * dy, -sy * dx + cy * dy
        if (abs(lx) <= o.get('size_x_m', 0.0) / 2 + margin
                and abs(ly) <= o.get('size_y_m', 0.0) / 2 + margin):
            return True
    if machine and machine.get('bucket'):
        cx, cy = machine['x'], machine['y']
        bx, by = machine['bucket']['x'] - cx, machine['bucket']['y'] - cy
        px, py = x - cx, y - cy
        t = min(max((px * bx + py * by) / max(bx * bx + by * by, 1e-9), 0.0), 1.0)
        if math.hypot(px - t * bx, py - t * by) <= BOOM_HALF_WIDTH_M + margin:
            return True
    return False


def _groups(points: Mapping[int, tuple[float, float]], sensor_xy: tuple[float, float],
            min_gap_m: float = 1.5, body_half_width_m: float = 0.4,
            margin_rad: float = math.radians(3.0)) -> list[dict[int, tuple[float, float]]]:
    """
    Split test positions into groups that can be rendered together.

    Two bodies share a revolution only when they are ``min_gap_m`` apart (never one cluster)
    and their bearings from the sensor differ by more than both their angular widths plus a
    margin (neither shadows the other). Greedy first fit.
    """
    def polar(p: tuple[float, float]) -> tuple[float, float]:
        dx, dy = p[0] - sensor_xy[0], p[1] - sensor_xy[1]
        return math.atan2(dy, dx), max(math.hypot(dx, dy), 0.1)

    groups: list[dict[int, tuple[float, float]]] = []
    for k, p in points.items():
        az, rng = polar(p)
        for g in groups:
            ok = True
            for q in g.values():
                az2, rng2 = polar(q)
                need = (math.atan(body_half_width_m / rng) + math.atan(body_half_width_m / rng2)
                        + margin_rad)
                if (math.hypot(p[0] - q[0], p[1] - q[1]) < min_gap_m
                        or abs(math.remainder(az - az2, 2 * math.pi)) < need):
                    ok = False
                    break
            if ok:
                g[k] = p
                break
        else:
            groups.append({k: p})
    return groups


def _body_points(rev: Any, placed: Mapping[int, Any]) -> dict[int, int]:
    """Simulated points on each placed test body (``test_<k>``) in one revolution."""
    ids = [o['object_id'] for o in rev.truth['objects']]
    return {k: int(np.sum(rev.object_index == ids.index(f'test_{k}')))
            for k in placed if f'test_{k}' in ids}


def _points_on_bodies(sim: Any, positions: Mapping[Any, tuple[float, float]], posture: str,
                      height: float, sensor_xy: tuple[float, float], n0: int,
                      revolutions: int) -> dict[Any, float]:
    """Mean simulated points per revolution on a test body at each position (no extraction)."""
    keys = list(positions)
    idx = {i: positions[key] for i, key in enumerate(keys)}
    out: dict[Any, float] = {}
    for placed in _groups(idx, sensor_xy):
        sim.clear_test_bodies()
        for i, (x, y) in placed.items():
            sim.add_test_body(x, y, posture, height, object_id=f'test_{i}')
        total = dict.fromkeys(placed, 0)
        for n in range(n0, n0 + revolutions):
            for i, cnt in _body_points(sim.revolution_index(n), placed).items():
                total[i] += cnt
        for i in placed:
            out[keys[i]] = total[i] / revolutions
    sim.clear_test_bodies()
    return out


def _in_sight(points: float, open_points: float, fov_share: float) -> bool:
    """Enough of the body's lasers land on it (see the module docstring)."""
    return (points >= UNSEEN_POINTS and points >= SIGHT_SHARE * open_points
            and fov_share >= SIGHT_SHARE)


def fov_share(sensor_z_m: float, ground_z_m: float, range_m: float, height_m: float) -> float:
    """
    Share of a body's height (standing on ``ground_z_m``) between the lowest and highest laser.

    ``range_m`` horizontal from the sensor; a level VLP-16 (+-15 deg): near a high mount
    only the head is within the lowest laser's reach, a part of the sensor's own blind zone
    however many points land on it.
    """
    from ros_cw_safety.velodyne.vlp16 import LASER_ELEVATION_DEG

    lo = sensor_z_m + range_m * math.tan(math.radians(float(np.min(LASER_ELEVATION_DEG))))
    hi = sensor_z_m + range_m * math.tan(math.radians(float(np.max(LASER_ELEVATION_DEG))))
    seen = min(hi, ground_z_m + height_m) - max(lo, ground_z_m)
    return max(seen, 0.0) / height_m if height_m > 0 else 0.0


def _without_scenery(scn: Any, simulator: type, machine: bool) -> Any:
    """
    A simulator of ``scn`` with no static objects, ropes or pit (level ground).

    ``machine=False`` also leaves the machine's bodies (and the doors) out of every scene
    state, keeping the sensor pose it gives a scanner on the machine: the body alone in the
    open field, as on the ISO 16001 test area.
    """
    sim = simulator(dataclasses.replace(scn, statics=(), ropes=(), pit=None))
    if not machine:
        scene = sim.scene
        state = scene.state

        def bodies_only(t: float) -> Any:
            st = state(t)
            st.bodies = [b for b in st.bodies if any(b is e for e in scene.extra)]
            return st

        scene.state = bodies_only
    return sim


def _full_radius(rings: np.ndarray, status: np.ndarray,
                 leave_out: tuple[str, ...]) -> float | None:
    """Largest ring up to which every testable grid point not in ``leave_out`` is detected."""
    full = None
    for ri, r in enumerate(rings):
        row = [s for s in status[ri] if s is not None and s not in leave_out]
        if row and all(s == DETECTED for s in row):
            full = float(r)
        elif row:
            break
    return full


def summary(result: Mapping[str, Any], targets_m: Mapping[str, float] = TARGET_M
            ) -> dict[str, Any]:
    """
    Per body, the detection-zone map within its target radius (issue 8: 15 m / 10 m).

    Grid points by status; the share detected outside the machine's own shadow (``blind``
    left out; the ISO 16001-style target is 1.0); the share detected in sight (``occluded``
    left out too); and the software misses (ring, bearing in degrees, points on the body,
    rate, what the extraction found there).
    """
    out: dict[str, Any] = {}
    for name, body in result['bodies'].items():
        target = targets_m.get(name, max(body['rings_m']))
        counts = dict.fromkeys((DETECTED, PARTIAL, MISSED, BLIND, OCCLUDED), 0)
        misses = []
        status = body.get('status') or []  # older results: no status, nothing counted
        vis = body.get('visible_share')
        for ri, r in enumerate(body['rings_m']):
            if r > target or ri >= len(status):
                continue
            for k, st in enumerate(status[ri]):
                if st is None:
                    continue
                counts[st] += 1
                if st in (PARTIAL, MISSED):
                    misses.append({'ring_m': r, 'bearing_deg': round(math.degrees(
                        body['bearings_rad'][k]), 1), 'points': body['points'][ri][k],
                        'rate': body['rate'][ri][k], 'found_as': body['found_as'][ri][k],
                        'visible_share': vis[ri][k] if vis else None})
        outside = counts[DETECTED] + counts[PARTIAL] + counts[MISSED] + counts[OCCLUDED]
        in_sight = outside - counts[OCCLUDED]
        out[name] = {
            'target_radius_m': target, 'grid_points': dict(counts),
            'share_detected_outside_shadow': (counts[DETECTED] / outside if outside else None),
            'share_detected_in_sight': counts[DETECTED] / in_sight if in_sight else None,
            'full_detection_radius_outside_shadow_m':
                body.get('full_detection_radius_outside_shadow_m'),
            'misses': misses,
        }
    return out


def warmup_revolutions(scn: Any, revolution_s: float, static_after_s: float,
                       margin_s: float = 1.0) -> int:
    """
    Revolutions of the empty scene before the test: longer than ``static_after_s``.

    Whole dig cycles where the machine does nothing else (it stands at the test in the pose it
    had at the start, so the map tests the same machine pose whatever the warm-up); 3 where
    its schedule changes the pose over time (idle, travel: its background would be learned
    elsewhere) or there is no machine (an indoor hall's doors follow their own schedule).
    """
    mach = getattr(scn, 'machine', None)
    if mach is None or mach.schedule:
        return 3
    period = float(mach.cycle.period_s)
    cycles = math.ceil((static_after_s + margin_s) / period)
    return int(round(cycles * period / revolution_s))


def detection_zone(scenario: str, *, rings_m: Sequence[float] = tuple(range(1, 21)),
                   step_deg: float = 15.0, revolutions: int = 10, required_rate: float = 0.9,
                   match_radius_m: float = 0.5, t_s: float = 0.0,
                   extraction_parameters: Mapping[str, Any] | None = None,
                   warmup: int | None = None,
                   bodies: Mapping[str, tuple[str, float]] = BODIES) -> dict[str, Any]:
    """
    The detection rate of each body at each grid point.

    Returns ``{'scenario', 'centre', 'forward_yaw_rad', 'required_rate', 'revolutions',
    'bodies': {name: {'rings_m', 'bearings_rad', 'rate' (rings x bearings, NaN = not
    testable), 'points' (mean simulated points on the body per revolution), 'status' and
    'found_as' (rings x bearings, see the module docstring; None = not testable),
    'open_points' and 'visible_share' (the points the body gets alone on level ground, and the
    share of those it gets in the scene; None where detected or not testable), 'height_m',
    'full_detection_radius_m', 'full_detection_radius_outside_shadow_m',
    'full_detection_radius_in_sight_m'}}}``; ``extraction_parameters`` (nested per section)
    override the scenario's own; ``warmup`` revolutions of the empty scene before the test
    (None: :func:`warmup_revolutions` for a fixed scanner, 3 for one on the machine).
    ``full_detection_radius_m`` is the largest ring up to which every testable grid point is
    detected (None: not even the first); the ``outside_shadow`` one leaves ``blind`` points
    out, the ``in_sight`` one ``occluded`` points too.
    """
    try:
        from ros_cw_safety.extraction.pipeline import Extractor
        from ros_cw_safety.sim.scenario import load_scenario
        from ros_cw_safety.sim.simulator import Simulator
    except ModuleNotFoundError as err:
        raise DetectionZoneError(f'needs the simulator and the extraction core ({err})') from err
    from ros_cw_safety.evaluation.runner import _merge, scenario_parameters
    from ros_cw_safety.evaluation.scorecard import sensor_to_site

    scn = dataclasses.replace(load_scenario(scenario), workers=())
    sim = Simulator(scn)
    cfg = _extraction_config(_merge(scenario_parameters(scenario).get('extraction', {}),
                                    dict(extraction_parameters or {})))
    if warmup is None:
        # A scanner on the machine is given no pose here, so its static map stays off: a
        # longer warm-up would learn nothing (given the odometry's pose, test bodies standing
        # still for the 10 revolutions were found 'static', backhoe_swing 168/2/4 -> 166/6/2).
        warmup = (warmup_revolutions(scn, sim.revolution_s, cfg.background.static_after_s)
                  if cfg.background.mode == 'fixed' else 3)
    n0 = int(math.floor(t_s / sim.revolution_s))
    # The extractor's background/plane state after the empty scene; each group starts from it.
    sim.clear_test_bodies()
    warm = Extractor(cfg)
    for n in range(n0, n0 + warmup):
        rev = sim.revolution_index(n)
        warm.process(rev.points, rev.stamp_ns)
    n0 += warmup
    probe = sim.revolution_index(n0).truth
    mach = probe.get('machine')
    if mach:
        centre = (mach['x'], mach['y'])
        forward = mach['yaw_undercarriage'] + mach['swing_yaw']
    else:
        centre = (probe['sensor_pose']['x'], probe['sensor_pose']['y'])
        forward = probe['sensor_pose']['yaw']
    sensor_xy = (probe['sensor_pose']['x'], probe['sensor_pose']['y'])
    hall = scn.hall  # indoors, only grid points inside the room are testable
    bearings = np.radians(np.arange(0.0, 360.0, step_deg))
    rings = np.asarray(rings_m, dtype=float)
    out: dict[str, Any] = {'scenario': scenario, 'centre': list(centre),
                           'forward_yaw_rad': forward, 'required_rate': required_rate,
                           'revolutions': revolutions, 'bodies': {}}
    # The scene without its static objects and pit, with and without the machine: what hides
    # a body out of sight (see the module docstring).
    open_sim = flat = None
    for name, (posture, height) in bodies.items():
        shape = (len(rings), len(bearings))
        rate = np.full(shape, np.nan)
        seen = np.full(shape, np.nan)
        found_as = np.full(shape, None, dtype=object)
        positions: dict[tuple[int, int], tuple[float, float]] = {}
        for ri, r in enumerate(rings):
            free = {}
            for k in range(len(bearings)):
                a = forward + bearings[k]
                x, y = centre[0] + r * math.cos(a), centre[1] + r * math.sin(a)
                inside = hall is None or bool(hall.contains_xy(np.array(x), np.array(y)))
                if inside and not _blocked(probe['objects'], x, y, machine=mach):
                    free[k] = (x, y)
                    positions[ri, k] = (x, y)
            for placed in _groups(free, sensor_xy):
                sim.clear_test_bodies()
                for k, (x, y) in placed.items():
                    sim.add_test_body(x, y, posture, height, object_id=f'test_{k}')
                hits = dict.fromkeys(placed, 0)
                npts = dict.fromkeys(placed, 0)
                other: dict[int, list[str]] = {k: [] for k in placed}
                ext = copy.deepcopy(warm)
                for n in range(n0, n0 + revolutions):
                    rev = sim.revolution_index(n)
                    for k, cnt in _body_points(rev, placed).items():
                        npts[k] += cnt
                    res = ext.process(rev.points, rev.stamp_ns)
                    cand = res.candidates
                    if len(cand) == 0:
                        for k in placed:
                            other[k].append('none')
                        continue
                    xyz = np.stack([cand['x'], cand['y'], cand['z']], axis=1).astype(float)
                    site = sensor_to_site(xyz, rev.truth['sensor_pose'])[:, :2]
                    worker = cand['object_class'] == c.CLASS_WORKER
                    for k, (x, y) in placed.items():
                        near = np.hypot(site[:, 0] - x, site[:, 1] - y) <= match_radius_m
                        if np.any(near & worker):
                            hits[k] += 1
                        else:
                            cls = [c.CLASS_NAMES.get(int(v), str(v))
                               for v in cand['object_class'][near]]
                            other[k].append(max(set(cls), key=cls.count) if cls else 'none')
                for k in placed:
                    rate[ri, k] = hits[k] / revolutions
                    seen[ri, k] = npts[k] / revolutions
                    if other[k]:
                        found_as[ri, k] = max(set(other[k]), key=other[k].count)
        sim.clear_test_bodies()
        status = np.full(shape, None, dtype=object)
        share = np.full(shape, np.nan)
        open_pts = np.full(shape, np.nan)
        pending = {key: xy for key, xy in positions.items() if rate[key] < required_rate}
        for key in positions:
            if key not in pending:
                status[key] = DETECTED
        if pending:
            if open_sim is None:
                open_sim = _without_scenery(scn, Simulator, machine=False)
            n_open = min(revolutions, 3)
            for key, pts in _points_on_bodies(open_sim, pending, posture, height, sensor_xy,
                                              n0, n_open).items():
                open_pts[key] = pts
                share[key] = seen[key] / pts if pts > 0 else 0.0
            sz = probe['sensor_pose']['z']
            top = 1.0 if posture == 'crouching' else float(height)
            fov = {key: fov_share(sz, float(scn.ground.height(x, y)), math.hypot(
                x - sensor_xy[0], y - sensor_xy[1]), top) for key, (x, y) in pending.items()}
            hidden = {key: xy for key, xy in pending.items()
                      if not _in_sight(seen[key], open_pts[key], fov[key])}
            for key in pending:
                if key not in hidden:
                    status[key] = PARTIAL if rate[key] > 0 else MISSED
            if hidden:
                if flat is None:
                    flat = _without_scenery(scn, Simulator, machine=True)
                flat_pts = _points_on_bodies(flat, hidden, posture, height, sensor_xy, n0,
                                             n_open)
                for key, pts in flat_pts.items():
                    status[key] = OCCLUDED if _in_sight(pts, open_pts[key], fov[key]) \
                        else BLIND
        full = None
        for ri, r in enumerate(rings):
            row = rate[ri][np.isfinite(rate[ri])]
            if len(row) and np.all(row >= required_rate):
                full = float(r)
            elif len(row):
                break
        out['bodies'][name] = {
            'rings_m': rings.tolist(), 'bearings_rad': bearings.tolist(),
            'rate': [[None if not math.isfinite(v) else float(v) for v in row] for row in rate],
            'points': [[None if not math.isfinite(v) else round(float(v), 1) for v in row]
                       for row in seen],
            'status': status.tolist(),
            'open_points': [[None if not math.isfinite(v) else round(float(v), 1) for v in row]
                            for row in open_pts],
            'visible_share': [[None if not math.isfinite(v) else round(float(v), 2) for v in row]
                              for row in share],
            'found_as': [[f if s not in (None, DETECTED) else None
                          for f, s in zip(frow, srow, strict=True)]
                         for frow, srow in zip(found_as.tolist(), status.tolist(), strict=True)],
            'height_m': 1.0 if posture == 'crouching' else float(height),
            'full_detection_radius_m': full,
            'full_detection_radius_outside_shadow_m': _full_radius(rings, status, (BLIND,)),
            'full_detection_radius_in_sight_m': _full_radius(rings, status, (BLIND, OCCLUDED)),
        }
    return out
