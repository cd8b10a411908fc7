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
``warmup`` revolutions of the empty scene (so its background is learned without the bodies);
the point counts as detected when a worker candidate lies within ``match_radius_m`` of the
body in at least ``required_rate`` of the revolutions (ISO 16001: 9 of 10).

To keep this affordable on a shared CPU, bodies that can neither shadow nor merge with each
other are placed together (one ring at a time, grouped by their bearing and distance as seen
from the sensor), each group with a fresh extractor.
Grid points inside the machine or a static object, or outside the room of an indoor scenario,
are not testable and marked as such. Per grid point the mean number of simulated points on the
body is kept too (``points``): a point never detected with (almost) no points on the body is
out of the sensor's sight (the machine's or a static object's shadow, or below the lowest laser
near a high mount), not a classification miss.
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


def _blocked(truth_objects: Sequence[dict], x: float, y: float, margin: float = 0.4) -> bool:
    """True when (x, y) lies inside the machine or a static object (with a margin)."""
    for o in truth_objects:
        if o.get('class') not in ('machine', 'truck', 'cone', 'post', 'chair', 'box'):
            continue
        dx, dy = x - o['x_m'], y - o['y_m']
        cy, sy = math.cos(o.get('yaw_rad', 0.0)), math.sin(o.get('yaw_rad', 0.0))
        lx, ly = cy * dx + sy * dy, -sy * dx + cy * dy
        if (abs(lx) <= o.get('size_x_m', 0.0) / 2 + margin
                and abs(ly) <= o.get('size_y_m', 0.0) / 2 + margin):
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


def detection_zone(scenario: str, *, rings_m: Sequence[float] = tuple(range(1, 21)),
                   step_deg: float = 15.0, revolutions: int = 10, required_rate: float = 0.9,
                   match_radius_m: float = 0.5, t_s: float = 0.0,
                   extraction_parameters: Mapping[str, Any] | None = None, warmup: int = 3,
                   bodies: Mapping[str, tuple[str, float]] = BODIES) -> dict[str, Any]:
    """
    The detection rate of each body at each grid point.

    Returns ``{'scenario', 'centre', 'forward_yaw_rad', 'required_rate', 'revolutions',
    'bodies': {name: {'rings_m', 'bearings_rad', 'rate' (rings x bearings, NaN = not
    testable), 'points' (mean simulated points on the body per revolution), 'height_m',
    'full_detection_radius_m'}}}``; ``extraction_parameters`` (nested per section) override the
    scenario's own; ``full_detection_radius_m`` is the
    largest ring up to which every testable grid point is detected (None: not even the first).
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
    for name, (posture, height) in bodies.items():
        rate = np.full((len(rings), len(bearings)), np.nan)
        seen = np.full((len(rings), len(bearings)), np.nan)
        for ri, r in enumerate(rings):
            free = {}
            for k in range(len(bearings)):
                a = forward + bearings[k]
                x, y = centre[0] + r * math.cos(a), centre[1] + r * math.sin(a)
                inside = hall is None or bool(hall.contains_xy(np.array(x), np.array(y)))
                if inside and not _blocked(probe['objects'], x, y):
                    free[k] = (x, y)
            for placed in _groups(free, sensor_xy):
                sim.clear_test_bodies()
                for k, (x, y) in placed.items():
                    sim.add_test_body(x, y, posture, height, object_id=f'test_{k}')
                hits = dict.fromkeys(placed, 0)
                npts = dict.fromkeys(placed, 0)
                ext = copy.deepcopy(warm)
                for n in range(n0, n0 + revolutions):
                    rev = sim.revolution_index(n)
                    ids = [o['object_id'] for o in rev.truth['objects']]
                    for k in placed:
                        if f'test_{k}' in ids:
                            npts[k] += int(np.sum(rev.object_index == ids.index(f'test_{k}')))
                    res = ext.process(rev.points, rev.stamp_ns)
                    cand = res.candidates[res.candidates['object_class'] == c.CLASS_WORKER]
                    if len(cand) == 0:
                        continue
                    xyz = np.stack([cand['x'], cand['y'], cand['z']], axis=1).astype(float)
                    site = sensor_to_site(xyz, rev.truth['sensor_pose'])[:, :2]
                    for k, (x, y) in placed.items():
                        if np.min(np.hypot(site[:, 0] - x, site[:, 1] - y)) <= match_radius_m:
                            hits[k] += 1
                for k in placed:
                    rate[ri, k] = hits[k] / revolutions
                    seen[ri, k] = npts[k] / revolutions
        sim.clear_test_bodies()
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
            'height_m': 1.0 if posture == 'crouching' else float(height),
            'full_detection_radius_m': full,
        }
    return out
