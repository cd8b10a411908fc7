"""
Extraction scored against the simulator's per-point ground truth (ros_cw_safety.sim).

Used by test_extraction_sim.py and bench/bench_extraction.py::

    from extraction_sim import evaluate
    score = evaluate('fixed_site', revolutions=range(0, 600, 20))
    score.summary()

Scoring (the issue's targets, per revolution):

- ground: a point is truth ground when the simulator labels it LABEL_GROUND (terrain, pit
  floor and walls); ours is ``label == LABEL_GROUND``; precision and recall over all points.
- workers: a truth worker counts when the simulator calls it visible (its
  ``min_points_visible`` returns), within 15 m (standing, walking) or 10 m (crouching,
  sitting) horizontally of the sensor, and is not mostly hidden: it returns at least
  ``min_visible_fraction`` of the points an unoccluded body of its height returns at its range
  (a worker behind the machine showing a shoulder is counted apart, in ``occluded``, with
  whether it was found). A worker
  candidate's truth is the object most of its points hit (ground points left out): it is a
  true positive when that is a worker not already matched, otherwise a false positive
  (a post, a rope, a cone, the truck, a second candidate on one person). A truth worker
  is found when a worker candidate holds it; two people merged into one candidate leave one
  missed.
- bucket (scanner on the machine): in each revolution where the bucket returns at least
  ``min_points`` points, the bucket candidate must be mostly bucket points.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety import points as P
from ros_cw_safety.extraction import ExtractionConfig, Extractor

UPRIGHT = ('standing', 'walking')
LOW = ('crouching', 'sitting')


@dataclass
class SimScore:
    """Counts over the scored revolutions; ratios as methods."""

    ground_tp: int = 0
    ground_fp: int = 0
    ground_fn: int = 0
    upright: dict = field(default_factory=lambda: {'tp': 0, 'fn': 0})
    low: dict = field(default_factory=lambda: {'tp': 0, 'fn': 0})
    occluded: dict = field(default_factory=lambda: {'tp': 0, 'fn': 0})
    worker_fp: int = 0
    worker_tp_candidates: int = 0
    bucket: dict = field(default_factory=lambda: {'hit': 0, 'revs': 0})
    revolutions: int = 0
    false_workers: Counter = field(default_factory=Counter)
    missed: list = field(default_factory=list)
    total_ms: list = field(default_factory=list)

    @staticmethod
    def _ratio(a: int, b: int) -> float:
        return a / b if b else float('nan')

    def ground_precision(self) -> float:
        """Ground-point precision."""
        return self._ratio(self.ground_tp, self.ground_tp + self.ground_fp)

    def ground_recall(self) -> float:
        """Ground-point recall."""
        return self._ratio(self.ground_tp, self.ground_tp + self.ground_fn)

    def worker_recall(self) -> float:
        """Standing and walking workers within 15 m found."""
        return self._ratio(self.upright['tp'], self.upright['tp'] + self.upright['fn'])

    def low_recall(self) -> float:
        """Crouching and sitting workers within 10 m found."""
        return self._ratio(self.low['tp'], self.low['tp'] + self.low['fn'])

    def worker_precision(self) -> float:
        """Worker candidates within 15 m that are a person."""
        return self._ratio(self.worker_tp_candidates, self.worker_tp_candidates + self.worker_fp)

    def bucket_rate(self) -> float:
        """Revolutions (with the bucket in view) whose bucket candidate is the bucket."""
        return self._ratio(self.bucket['hit'], self.bucket['revs'])

    def summary(self) -> dict:
        """Every ratio and its sample size."""
        return {
            'revolutions': self.revolutions,
            'ground_precision': round(self.ground_precision(), 4),
            'ground_recall': round(self.ground_recall(), 4),
            'worker_recall': round(self.worker_recall(), 4),
            'worker_precision': round(self.worker_precision(), 4),
            'upright_workers': self.upright['tp'] + self.upright['fn'],
            'low_recall': round(self.low_recall(), 4),
            'low_workers': self.low['tp'] + self.low['fn'],
            'occluded_found': f"{self.occluded['tp']}/{self.occluded['tp'] + self.occluded['fn']}",
            'bucket_rate': round(self.bucket_rate(), 4),
            'bucket_revolutions': self.bucket['revs'],
            'false_workers': dict(self.false_workers),
            'median_total_ms': round(float(np.median(self.total_ms)), 2) if self.total_ms
            else float('nan'),
        }


def scenario_config(name: str) -> ExtractionConfig:
    """The extraction config a site engineer sets for the scenario (as the evaluation does)."""
    from ros_cw_safety.config import from_mapping
    from ros_cw_safety.evaluation.runner import scenario_parameters

    params = scenario_parameters(name)['extraction']
    front = _front_offset(name)
    if front is not None:
        params.setdefault('machine', {})['front_offset_m'] = front
    default = ExtractionConfig()
    kwargs = {sec: from_mapping(type(getattr(default, sec)), dict(v), f'extraction.{sec}.')
              for sec, v in params.items()}
    return ExtractionConfig(**kwargs)


def _front_offset(name: str) -> float | None:
    """
    The boom plane's sideways offset from a machine-mounted sensor (measured at installation).

    The simulator's boom foot is 0.25 m right of the swing centre (sim.scene.MachineModel).
    """
    from ros_cw_safety.sim import load_scenario

    scn = load_scenario(name)
    if scn.sensor.mount != 'machine' or scn.machine is None:
        return None
    return round(-0.25 - float(scn.sensor.y), 3)


def _pose_matrix(pose: dict) -> np.ndarray:
    c, s = np.cos(pose['yaw']), np.sin(pose['yaw'])
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = pose['x'], pose['y'], pose['z']
    return m


_ELEV = np.radians(np.arange(-15.0, 16.0, 2.0))


def unoccluded_points(range_m: float, sensor_over_feet_m: float, height_m: float,
                      column_deg: float = 0.2, width_m: float = 0.45) -> float:
    """Returns of an unoccluded body (width x height) standing at a horizontal range."""
    z = sensor_over_feet_m + range_m * np.tan(_ELEV)
    rings = np.count_nonzero((z >= 0.0) & (z <= height_m))
    return rings * width_m / (max(range_m, 0.5) * np.radians(column_deg))


def score_revolution(score: SimScore, rev, res, *, worker_range_m: float = 15.0,
                     low_range_m: float = 10.0, min_points: int = 5,
                     min_visible_fraction: float = 0.3, on_machine: bool = False) -> None:
    """Add one simulator revolution's extraction result ``res`` to ``score``."""
    score.revolutions += 1
    score.total_ms.append(res.timings_ms['total'])
    truth_g = rev.labels == P.LABEL_GROUND
    ours_g = res.label == P.LABEL_GROUND
    score.ground_tp += int(np.count_nonzero(ours_g & truth_g))
    score.ground_fp += int(np.count_nonzero(ours_g & ~truth_g))
    score.ground_fn += int(np.count_nonzero(~ours_g & truth_g))
    objects = rev.truth['objects']
    pose = rev.truth['sensor_pose']
    # Each candidate's dominant truth object (ignoring ground hits), by a bincount on a
    # joint (candidate, object) index.
    # Ropes are not truth objects (object_index -1, label static): they count as ``rope``.
    k = res.candidates.size
    n_obj = len(objects) + 1
    obj = np.where(rev.object_index >= 0, rev.object_index, n_obj - 1)
    sel = (res.cluster_id >= 0) & ~truth_g
    dominant = np.full(k, -1, dtype=np.int64)
    if k and np.any(sel):
        joint = np.bincount(res.cluster_id[sel].astype(np.int64) * n_obj
                            + obj[sel], minlength=k * n_obj).reshape(k, n_obj)
        has = joint.max(axis=1) > 0
        dominant[has] = np.argmax(joint[has], axis=1)
    cls = res.candidates['object_class']
    rng = res.candidates['range_m']
    matched = set()
    for i in np.flatnonzero(cls == contract.CLASS_WORKER):
        oi = int(dominant[i])
        is_person = 0 <= oi < len(objects) and objects[oi]['class'] == 'worker'
        if is_person and oi not in matched:
            matched.add(oi)
            if rng[i] <= worker_range_m:
                score.worker_tp_candidates += 1
        elif rng[i] <= worker_range_m:
            score.worker_fp += 1
            what = 'ground' if oi < 0 else 'rope' if oi == len(objects) else objects[oi]['class']
            score.false_workers[what] += 1
    for oi, o in enumerate(objects):
        if o['class'] != 'worker' or not o['visible'] or o['n_points'] < min_points:
            continue
        r = float(np.hypot(o['x_m'] - pose['x'], o['y_m'] - pose['y']))
        low = o['posture'] in LOW
        if r > (low_range_m if low else worker_range_m):
            continue
        feet = o['z_m'] - o['size_z_m'] / 2
        full = unoccluded_points(r, pose['z'] - feet, o['size_z_m'])
        hidden = o['n_points'] < min_visible_fraction * full
        bucket = score.occluded if hidden else score.low if low else score.upright
        hit = oi in matched
        bucket['tp' if hit else 'fn'] += 1
        if not hit and not hidden:
            score.missed.append((rev.index, o['object_id'], o['posture'], round(r, 1),
                                 o['n_points']))
    if on_machine:
        b = [i for i, o in enumerate(objects) if o['class'] == 'bucket']
        if b and objects[b[0]]['n_points'] >= min_points:
            score.bucket['revs'] += 1
            bc = np.flatnonzero(cls == contract.CLASS_BUCKET)
            if bc.size and int(dominant[bc[0]]) == b[0]:
                score.bucket['hit'] += 1


def evaluate(scenario: str | object, revolutions, *, cfg: ExtractionConfig | None = None,
             seed: int = 0, warmup: int = 0, score_from: int = 0, bodies=None,
             score: SimScore | None = None, **kwargs) -> SimScore:
    """
    Run the extraction on simulator revolutions of a scenario and score them.

    ``scenario`` a shipped name or a loaded Scenario (then ``cfg`` is required); ``revolutions``
    the indices scored (processed in order, each preceded by ``warmup`` unscored ones so the
    static map sees continuous time before it); revolutions before ``score_from`` are
    processed but not scored (the static map's learning period). ``bodies(sim, index)`` may
    place test bodies before each revolution. The scanner's pose from the truth stands in for
    the odometry (odom = the first processed revolution's sensor frame).
    """
    from ros_cw_safety.sim import Simulator, load_scenario

    scn = load_scenario(scenario) if isinstance(scenario, str) else scenario
    if cfg is None:
        cfg = scenario_config(scenario)
    sim = Simulator(scn, seed=seed, t0_ns=0)
    ex = Extractor(cfg)
    score = score or SimScore()
    odom0 = None
    on_machine = cfg.machine.on_machine
    for n in revolutions:
        for m in list(range(max(0, n - warmup), n)) + [n]:
            if bodies is not None:
                sim.clear_test_bodies()
                bodies(sim, m)
            rev = sim.revolution_index(m)
            pose = _pose_matrix(rev.truth['sensor_pose'])
            if odom0 is None:
                odom0 = np.linalg.inv(pose)
            sensor_pose = odom0 @ pose if cfg.background.mode == 'odometry' else None
            res = ex.process(rev.points, rev.stamp_ns, sensor_pose)
            if m == n and n >= score_from:
                score_revolution(score, rev, res, on_machine=on_machine, **kwargs)
    return score


def sloped(name: str, slope_x: float, slope_y: float):
    """A shipped scenario with its ground tilted (z = slope_x x + slope_y y), pit kept."""
    from ros_cw_safety.sim import load_scenario

    scn = load_scenario(name)
    return dataclasses.replace(scn, ground=dataclasses.replace(scn.ground, slope_x=slope_x,
                                                               slope_y=slope_y))
