"""
Synthetic worker/beacon/track series for testing and benchmarking identity fusion (pure).

Workers walk on the site; the LiDAR tracker sees each as a track at 10 Hz (position noise,
optional gaps and view exits); each tag's sightings arrive irregularly (advertising period
plus the scanner's losses) with log-distance path loss, a per-tag calibration bias, Gaussian
fading and occasional deep body-shadowing dips. A person may carry two tags (left and right
front pocket, as the simulator wears them: facing 45 degrees outwards), each heard on its own.
:func:`run` drives :class:`IdentityFusion`
through a scenario exactly as the node does and :func:`score` measures it like the
scorecard (accuracy of matched track-time after 15 s of co-observation, time to the first
correct label, label flips, untagged persons carrying a name).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety.ble.registry import Beacon, Worker, WorkerRegistry
from ros_cw_safety.fusion.identity import FusionConfig, IdentityFusion, TrackObs

UUID = '6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01'
Path = Callable[[float], tuple[float, float]]  # t (s) -> (x, y) in odom, m


@dataclass
class Person:
    """One person in a scenario."""

    name: str
    path: Path
    beacon_minor: int | None  # None: untagged
    visible: Callable[[float], bool] = lambda t: True  # in the LiDAR's view and tracked
    bias_db: float = 0.0  # the tag's calibration error
    track_id: int = 0  # set by the scenario (a new id after each view gap)
    heading: float | None = None  # last walking direction (body blocking of the tag)
    tags: int = 1  # 1: one tag in front; 2: left and right front pocket
    silent_from_s: dict[int, float] = field(default_factory=dict)  # tag -> falls silent at


@dataclass
class Noise:
    """Sensor imperfections."""

    rssi_sigma_db: float = 4.0
    shadow_prob: float = 0.05  # chance an advertisement is body-shadowed
    shadow_db: float = 12.0
    body_loss_db: float = 8.0  # tag in a front pocket, worker facing away from the antenna
    advert_period_s: float = 0.3  # scanner receives one advertisement per ~period ...
    loss_prob: float = 0.5  # ... of which this share is lost (kernel de-dup, scan windows)
    track_sigma_m: float = 0.1
    tx_power_dbm: float = -63.0


@dataclass
class Scenario:
    """People, a duration and the noise."""

    people: list[Person]
    duration_s: float
    noise: Noise = field(default_factory=Noise)
    antenna: Callable[[float], tuple[float, float]] = lambda t: (0.0, 0.0)


def registry_for(people: list[Person]) -> WorkerRegistry:
    """A registry with one worker per tagged person (worker_id = person name)."""
    return WorkerRegistry(
        Worker(p.name, p.name, 'labourer', UUID, 100, p.beacon_minor,
               more_beacons=tuple(Beacon(UUID, 100 + k, p.beacon_minor)
                                  for k in range(1, p.tags)))
        for p in people if p.beacon_minor is not None)


def beacon_of(p: Person, tag: int = 0) -> str:
    """The contract beacon id of a tagged person's ``tag``-th tag (major 100 + tag)."""
    return contract.beacon_key(UUID, 100 + tag, p.beacon_minor or 0)


def _turn(p: Person, tag: int) -> float:
    """Facing of the tag relative to the body (rad): side pockets face 45 degrees out."""
    return 0.0 if p.tags == 1 or tag >= 2 else (math.pi / 4, -math.pi / 4)[tag]


@dataclass
class Trace:
    """What fusion said per revolution."""

    t_s: list[float] = field(default_factory=list)
    # per revolution: track_id -> (status, worker_id)
    labels: list[dict[int, tuple[str, str]]] = field(default_factory=list)
    # per revolution: beacon -> status of the beacons reported without a track
    beacons: list[dict[str, str]] = field(default_factory=list)
    truth: dict[int, str] = field(default_factory=dict)  # track_id -> person name
    birth_s: dict[int, float] = field(default_factory=dict)


def run(sc: Scenario, cfg: FusionConfig | None = None, seed: int = 0) -> Trace:
    """Drive IdentityFusion through the scenario at 10 Hz."""
    rng = np.random.default_rng(seed)
    fusion = IdentityFusion(cfg or FusionConfig(), registry_for(sc.people))
    nz = sc.noise
    for p in sc.people:
        p.heading = None
    # Pre-draw each tag's sighting times.
    sightings: list[tuple[float, Person, int]] = []
    for p in sc.people:
        if p.beacon_minor is None:
            continue
        for tag in range(p.tags):
            t = rng.uniform(0, nz.advert_period_s)
            end = min(sc.duration_s, p.silent_from_s.get(tag, math.inf))
            while t < end:
                if rng.random() > nz.loss_prob:
                    sightings.append((t, p, tag))
                t += nz.advert_period_s * rng.uniform(0.8, 1.2)
    sightings.sort(key=lambda s: s[0])
    trace = Trace()
    next_id = 1
    was_visible = {p.name: False for p in sc.people}
    k = 0
    t0_ns = 1_700_000_000 * 10**9
    for step in range(int(sc.duration_s * 10)):
        t = step * 0.1
        ant = sc.antenna(t)
        while k < len(sightings) and sightings[k][0] <= t:
            ts, p, tag = sightings[k]
            x, y = p.path(ts)
            ax, ay = sc.antenna(ts)
            d = math.sqrt((x - ax) ** 2 + (y - ay) ** 2 + 1.5 ** 2)
            rssi = nz.tx_power_dbm - 20 * math.log10(d) + p.bias_db + rng.normal(
                0, nz.rssi_sigma_db) - nz.body_loss_db * _blocked(p, ts, (ax, ay),
                                                                  _turn(p, tag))
            if rng.random() < nz.shadow_prob:
                rssi -= nz.shadow_db
            fusion.add_sighting(beacon_of(p, tag), t0_ns + int(ts * 1e9), round(rssi),
                                nz.tx_power_dbm)
            k += 1
        tracks = []
        for p in sc.people:
            vis = p.visible(t)
            if vis and not was_visible[p.name]:
                p.track_id = next_id
                trace.truth[next_id] = p.name
                trace.birth_s[next_id] = t
                next_id += 1
            was_visible[p.name] = vis
            if vis:
                x, y = p.path(t)
                tracks.append(TrackObs(p.track_id, x + rng.normal(0, nz.track_sigma_m),
                                       y + rng.normal(0, nz.track_sigma_m)))
        res = fusion.update(tracks, t0_ns + int(t * 1e9), ant)
        trace.t_s.append(t)
        trace.labels.append({tid: (i.status, i.worker.worker_id if i.worker and
                                   i.status == contract.IDENTITY_MATCHED else '')
                             for tid, i in res.tracks.items()})
        trace.beacons.append({b.beacon: b.status for b in res.beacons})
    return trace


def _blocked(p: Person, t: float, antenna: tuple[float, float], turn: float = 0.0) -> float:
    """
    Body blocking 0..1 of a person's tag facing ``turn`` off the heading (as the simulator).

    Heading: the walking direction, kept while standing (the last one, or facing the antenna
    before the first step).
    """
    x0, y0 = p.path(t - 0.5)
    x1, y1 = p.path(t + 0.5)
    x, y = p.path(t)
    to_rx = math.atan2(antenna[1] - y, antenna[0] - x)
    if math.hypot(x1 - x0, y1 - y0) >= 0.3:
        p.heading = math.atan2(y1 - y0, x1 - x0)
    heading = to_rx if p.heading is None else p.heading
    off = abs(math.remainder(to_rx - heading - turn, 2 * math.pi))
    u = min(max((off - math.pi / 3) / (math.pi / 3), 0.0), 1.0)
    return u * u * (3 - 2 * u)


@dataclass(frozen=True)
class Score:
    """Scorecard-like numbers of one run."""

    accuracy: float  # correct share of MATCHED track-time after 15 s of co-observation
    coverage: float  # MATCHED share of tagged track-time after 15 s of co-observation
    time_to_first_correct_s: list[float]
    flips: int  # a track's worker label changing between two workers
    untagged_named_s: float  # time an untagged person carried a worker's name


def score(sc: Scenario, trace: Trace, after_s: float = 15.0) -> Score:
    """Measure a trace against the scenario's truth."""
    tagged = {p.name for p in sc.people if p.beacon_minor is not None}
    matched = correct = tagged_time = 0
    first: dict[int, float] = {}
    last_label: dict[int, str] = {}
    flips = 0
    untagged_named = 0.0
    for t, labels in zip(trace.t_s, trace.labels, strict=True):
        for tid, (status, wid) in labels.items():
            person = trace.truth[tid]
            if wid and person not in tagged:
                untagged_named += 0.1
            if wid:
                if tid in last_label and last_label[tid] != wid:
                    flips += 1
                last_label[tid] = wid
                if wid == person and tid not in first:
                    first[tid] = t - trace.birth_s[tid]
            if person in tagged and t - trace.birth_s[tid] >= after_s:
                tagged_time += 1
                if status == contract.IDENTITY_MATCHED:
                    matched += 1
                    correct += wid == person
    return Score(correct / matched if matched else float('nan'),
                 matched / tagged_time if tagged_time else float('nan'),
                 sorted(first.values()), flips, untagged_named)


# --- scenarios ------------------------------------------------------------------------------
def _wander(rng: np.random.Generator, r_lo: float = 4.0, r_hi: float = 25.0) -> Path:
    """A smooth random walk (sum of slow sinusoids) inside an annulus around the machine."""
    r0, a0 = rng.uniform(r_lo + 2, r_hi - 2), rng.uniform(0, 2 * math.pi)
    fr, fa = rng.uniform(0.01, 0.05, 2), rng.uniform(0.005, 0.02, 2)
    pr, pa = rng.uniform(0, 2 * math.pi, 2), rng.uniform(0, 2 * math.pi, 2)
    amp_r = min(r0 - r_lo, r_hi - r0)

    def path(t: float) -> tuple[float, float]:
        r = r0 + amp_r * 0.5 * (math.sin(2 * math.pi * fr[0] * t + pr[0])
                                + math.sin(2 * math.pi * fr[1] * t + pr[1]))
        a = a0 + 1.5 * (math.sin(2 * math.pi * fa[0] * t + pa[0])
                        + math.sin(2 * math.pi * fa[1] * t + pa[1]))
        return r * math.cos(a), r * math.sin(a)

    return path


def site(n_tagged: int = 4, n_untagged: int = 1, duration_s: float = 120.0,
         seed: int = 0, swing: bool = False, tags: int = 1) -> Scenario:
    """Random wandering workers (+ untagged visitors); ``swing``: the antenna moves."""
    rng = np.random.default_rng(seed)
    people = [Person(f'w{i + 1}', _wander(rng), i + 1, bias_db=float(rng.normal(0, 2.0)),
                     tags=tags)
              for i in range(n_tagged)]
    people += [Person(f'visitor{i + 1}', _wander(rng), None) for i in range(n_untagged)]
    antenna = (lambda t: (1.5 * math.cos(0.3 * t), 1.5 * math.sin(0.3 * t))) if swing else (
        lambda t: (0.0, 0.0))
    return Scenario(people, duration_s, antenna=antenna)
