"""Extraction scorecard against ground truth (simulator revolutions or analytic scenes)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety import points as P


@dataclass
class Score:
    """Accumulated counts; ratios as properties."""

    ground_tp: int = 0
    ground_fp: int = 0
    ground_fn: int = 0
    workers: dict = field(default_factory=lambda: {'tp': 0, 'fn': 0, 'fp': 0})
    crouching: dict = field(default_factory=lambda: {'tp': 0, 'fn': 0})
    bucket: dict = field(default_factory=lambda: {'hit': 0, 'revs': 0})
    missed: list = field(default_factory=list)

    def ground_precision(self) -> float:
        """Ground-point precision."""
        return self.ground_tp / max(self.ground_tp + self.ground_fp, 1)

    def ground_recall(self) -> float:
        """Ground-point recall."""
        return self.ground_tp / max(self.ground_tp + self.ground_fn, 1)

    def worker_recall(self) -> float:
        """Standing/walking worker recall."""
        w = self.workers
        return w['tp'] / max(w['tp'] + w['fn'], 1)

    def worker_precision(self) -> float:
        """Worker-candidate precision."""
        w = self.workers
        return w['tp'] / max(w['tp'] + w['fp'], 1)

    def crouching_recall(self) -> float:
        """Crouching worker recall."""
        c = self.crouching
        return c['tp'] / max(c['tp'] + c['fn'], 1)

    def bucket_rate(self) -> float:
        """Fraction of revolutions with the bucket identified."""
        return self.bucket['hit'] / max(self.bucket['revs'], 1)

    def summary(self) -> dict[str, float]:
        """All ratios."""
        return {'ground_precision': self.ground_precision(), 'ground_recall': self.ground_recall(),
                'worker_recall': self.worker_recall(), 'worker_precision': self.worker_precision(),
                'crouching_recall': self.crouching_recall(), 'bucket_rate': self.bucket_rate(),
                'workers': self.workers['tp'] + self.workers['fn'],
                'crouching': self.crouching['tp'] + self.crouching['fn']}


def score_ground(score: Score, label: np.ndarray, truth_ground: np.ndarray) -> None:
    """Add one revolution's ground labels against the truth (both (N,) bool-able)."""
    g = label == P.LABEL_GROUND
    score.ground_tp += int(np.count_nonzero(g & truth_ground))
    score.ground_fp += int(np.count_nonzero(g & ~truth_ground))
    score.ground_fn += int(np.count_nonzero(~g & truth_ground))


def score_objects(score: Score, cands: np.ndarray, workers: list[tuple[float, float, bool]],
                  *, worker_range_m: float = 15.0, crouch_range_m: float = 10.0,
                  match_m: float = 0.7, others: list[tuple[float, float]] = (),
                  bucket_xy: tuple[float, float] | None = None) -> None:
    """
    Match one revolution's candidates to the visible truth workers (sensor frame x, y, crouch).

    A worker is found when a worker candidate lies within ``match_m``; a worker candidate
    within ``worker_range_m`` that matches no truth worker is a false positive (candidates on
    ``others``, truth objects that are partly a person's size, count only when they match no
    worker either).
    """
    wc = cands[cands['object_class'] == contract.CLASS_WORKER]
    used = np.zeros(wc.size, dtype=bool)
    for x, y, crouch in workers:
        r = np.hypot(x, y)
        if r > (crouch_range_m if crouch else worker_range_m):
            continue
        d = np.hypot(wc['x'] - x, wc['y'] - y) if wc.size else np.zeros(0)
        hit = wc.size > 0 and d.min() <= match_m
        if hit:
            used[int(np.argmin(d))] = True
        bucket = score.crouching if crouch else score.workers
        bucket['tp' if hit else 'fn'] += 1
        if not hit:
            score.missed.append((x, y, crouch))
    for i in np.flatnonzero(~used):
        if np.hypot(wc['x'][i], wc['y'][i]) <= worker_range_m:
            score.workers['fp'] += 1
    if bucket_xy is not None:
        score.bucket['revs'] += 1
        b = cands[cands['object_class'] == contract.CLASS_BUCKET]
        if b.size and np.hypot(b['x'][0] - bucket_xy[0], b['y'][0] - bucket_xy[1]) <= 1.0:
            score.bucket['hit'] += 1


def sim_workers(rev, min_points: int = 5) -> list[tuple[float, float, bool]]:
    """Visible truth workers of a simulator revolution in the sensor frame (x, y, crouching)."""
    pose = rev.truth['sensor_pose']
    c, s = np.cos(-pose['yaw']), np.sin(-pose['yaw'])
    out = []
    for o in rev.truth['objects']:
        if o['class'] != 'worker' or not o['visible'] or o['n_points'] < min_points:
            continue
        dx, dy = o['x_m'] - pose['x'], o['y_m'] - pose['y']
        out.append((c * dx - s * dy, s * dx + c * dy, o['posture'] == 'crouching'))
    return out
