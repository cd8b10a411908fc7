"""
Which worker is which track: iBeacon distance series matched to LiDAR tracks (pure core).

The companion paper links each beacon UUID to a LiDAR track by pattern matching of the
temporal distance series: RSSI ranging is biased and noisy, but its trend follows the
worker's true distance to the receiver. Here, for every (beacon, track) pair over a sliding
window:

1. the track's distance to the receiver antenna (moved with the machine by odometry) is
   interpolated at each sighting's receive time; the path-loss model turns it into the RSSI
   the beacon *should* have shown: ``RSS = TxPower - 10 n log10(d)``;
2. the residuals (raw RSSI minus predicted, dB) get a per-beacon bias (MAP under a Gaussian
   prior of ``bias_sigma_db``: a tag's calibration error) removed, and a robust Huber loss of
   scale ``rssi_sigma_db`` (fading, body shadowing) is summed — the negative log-likelihood
   of the pair. Level and trend both count: a track whose distance moves differently from
   the beacon's leaves residuals no bias can absorb;
3. one global assignment (Hungarian, with a "no track" option per beacon at
   ``no_track_cost``) minimises the total mean loss per sample over all beacons (rows are
   not weighted by sample count, so a beacon heard more often does not win a track from
   one heard less often on volume alone);
4. each assigned pair's *margin* is how much worse the best assignment without it is, times
   the beacon's effective number of independent samples — a log-likelihood ratio against
   the best alternative explanation. MATCHED needs
   ``match_llr`` (default 4.0: 55:1 odds); a held match is kept down to ``keep_llr`` and enjoys a
   ``hold_bonus_llr`` per sample in the assignment, so labels do not flip on noise; below
   that the track and every other candidate of the beacon are AMBIGUOUS — never a guess.

Per track the result is MATCHED (worker, confidence = posterior odds of the margin),
AMBIGUOUS (a beacon could be this track but not decisively), NO_CANDIDATE (no fused beacon
fits: an untagged person or a non-person), or STALE (no sighting at all for
``sightings_stale_s``, or its matched beacon went silent). Beacons without a track are
reported too (worker occluded or out of the LiDAR's view).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from ros_cw_safety import contract
from ros_cw_safety.ble.registry import Worker, WorkerRegistry
from ros_cw_safety.config import meta, validate

_BIG = 1e12


@dataclass(frozen=True)
class FusionConfig:
    """Identity fusion."""

    window_s: float = field(default=20.0, metadata=meta(
        'Sliding window of the distance-series matching.', min=2.0, max=120.0))
    min_samples: int = field(default=5, metadata=meta(
        'Sightings a pair needs in the window before it is a candidate.', min=2))
    min_overlap_s: float = field(default=3.0, metadata=meta(
        'Time span of co-observation a pair needs before it is a candidate.', min=0.0))
    path_loss_exponent: float = field(default=2.0, metadata=meta(
        'n of RSS = TxPower - 10 n log10(d) (the paper: 2).', min=1.0, max=6.0))
    rssi_sigma_db: float = field(default=4.0, metadata=meta(
        'Per-advertisement RSSI noise (fading, shadowing): scale of the robust loss.',
        min=0.5, max=20.0))
    bias_sigma_db: float = field(default=2.5, metadata=meta(
        'Spread of a tag\'s RSSI calibration error (prior of the per-beacon bias).',
        min=0.1, max=20.0))
    learned_bias_sigma_db: float = field(default=1.0, metadata=meta(
        'Prior spread of a tag\'s bias once learned from its confident matches (a tag\'s '
        'calibration is its own: a beacon must not jump to a track that needs another bias).',
        min=0.1, max=20.0))
    bias_learning_s: float = field(default=30.0, metadata=meta(
        'Time constant of the per-tag bias learned while MATCHED.', min=1.0))
    huber_k: float = field(default=1.5, metadata=meta(
        'Huber threshold in sigmas: residuals beyond it count linearly.', min=0.5, max=10.0))
    loss_cap: float = field(default=100.0, metadata=meta(
        'Most one sighting can cost (100: no cap; a cap of ~2 makes shadowed advertisements '
        'cheaper but slowed identification in the synthetic evaluation).', min=0.5, max=100.0))
    max_cost: float = field(default=1.5, metadata=meta(
        'Gate: mean loss per sample above which a pair is no candidate (0.5 = a perfect fit '
        'with Gaussian noise).', min=0.2, max=20.0))
    no_track_cost: float = field(default=1.0, metadata=meta(
        'Mean loss per sample of the hypothesis "this beacon\'s worker is not tracked" '
        '(occluded, out of view): a track must explain a beacon better than this.',
        min=0.2, max=20.0))
    decorrelation_s: float = field(default=0.5, metadata=meta(
        'Sightings closer than this are not independent evidence (shadowing lasts).',
        min=0.01, max=10.0))
    match_llr: float = field(default=4.0, metadata=meta(
        'Log-likelihood margin over the best alternative to declare a new MATCHED.',
        min=0.1))
    keep_llr: float = field(default=1.5, metadata=meta(
        'Margin down to which an existing match is kept (hysteresis).', min=0.0))
    hold_bonus_llr: float = field(default=0.3, metadata=meta(
        'Per-sample cost bonus of the currently matched pair in the assignment.', min=0.0))
    switch_hold_s: float = field(default=5.0, metadata=meta(
        'After a match ends, neither its track nor its beacon is MATCHED to another partner '
        'for this long (a label change always passes through AMBIGUOUS).', min=0.0))
    track_max_gap_s: float = field(default=0.6, metadata=meta(
        'Track samples further apart than this are not interpolated across.', min=0.05))
    beacon_timeout_s: float = field(default=8.0, metadata=meta(
        'A beacon unheard for this long is no candidate; a track matched to it turns STALE.',
        min=0.5))
    sightings_stale_s: float = field(default=5.0, metadata=meta(
        'No sighting of any beacon for this long: every identity is STALE.', min=0.5))
    antenna_height_above_beacon_m: float = field(default=1.0, metadata=meta(
        'Height of the receiver antenna above the tags (worn at hip height).',
        min=-10.0, max=20.0))
    candidate_classes: tuple[str, ...] = field(default=('worker', 'unknown'), metadata=meta(
        'Track classes that may carry a worker identity.'))
    fuse_unknown_beacons: bool = field(default=False, metadata=meta(
        'Also fuse iBeacons that are not in the worker registry.'))

    def __post_init__(self) -> None:
        validate(self)
        if self.keep_llr > self.match_llr:
            from ros_cw_safety.errors import ConfigError

            raise ConfigError('keep_llr: must be <= match_llr')


@dataclass(frozen=True)
class TrackObs:
    """One track at one revolution (positions in odom)."""

    track_id: int
    x_m: float
    y_m: float
    object_class: str = 'worker'


@dataclass(frozen=True)
class Identity:
    """The identity of one track (contract IDENTITY_KEYS)."""

    track_id: int
    status: str  # MATCHED | AMBIGUOUS | NO_CANDIDATE | STALE
    confidence: float
    beacon: str = ''
    worker: Worker | None = None

    def values(self) -> dict[str, object]:
        """IDENTITY_KEYS KeyValues; worker fields empty unless MATCHED."""
        w = self.worker if self.status == contract.IDENTITY_MATCHED else None
        return {'identity': self.status, 'identity_confidence': self.confidence,
                'worker_id': w.worker_id if w else '', 'worker_name': w.name if w else '',
                'role': w.role if w else '',
                'beacon': self.beacon if self.status == contract.IDENTITY_MATCHED else ''}


@dataclass(frozen=True)
class BeaconReport:
    """A fused beacon that carries no track this update."""

    beacon: str
    status: str  # NO_CANDIDATE | AMBIGUOUS | STALE
    distance_m: float
    last_sighting_ns: int
    worker: Worker | None


@dataclass(frozen=True)
class FusionResult:
    """Output of one update."""

    stamp_ns: int
    tracks: dict[int, Identity]
    beacons: list[BeaconReport]


@dataclass(frozen=True)
class PairScore:
    """Fit of one beacon's series to one track's distance series."""

    n: int
    mean_loss: float
    bias_db: float


class _BeaconSeries:
    __slots__ = ('t', 'rss', 'tx', 'distance_m', 'worker')

    def __init__(self, worker: Worker | None) -> None:
        self.t: deque[int] = deque()
        self.rss: deque[float] = deque()
        self.tx: deque[float] = deque()
        self.distance_m = math.nan
        self.worker = worker


class _TrackSeries:
    __slots__ = ('t', 'd', 'cls')

    def __init__(self) -> None:
        self.t: deque[int] = deque()
        self.d: deque[float] = deque()
        self.cls = 'unknown'


def huber(x: np.ndarray, k: float) -> np.ndarray:
    """Huber loss of standardised residuals: x^2/2 inside k, linear outside."""
    a = np.abs(x)
    return np.where(a <= k, 0.5 * x * x, k * (a - 0.5 * k))


class IdentityFusion:
    """Beacon distance series x track distance series -> identities (no ROS, no clock)."""

    def __init__(self, cfg: FusionConfig | None = None,
                 registry: WorkerRegistry | None = None) -> None:
        self.cfg = cfg or FusionConfig()
        self.registry = registry or WorkerRegistry()
        self._beacons: dict[str, _BeaconSeries] = {}
        self._tracks: dict[int, _TrackSeries] = {}
        self._held: dict[str, int] = {}  # beacon -> track of the current match
        self._silent: dict[int, str] = {}  # track -> its matched beacon that went silent
        self._released: dict[tuple[str, int], int] = {}  # ended match -> end stamp
        self._last_sighting_ns: int | None = None
        # beacon -> (learned bias dB, seconds of confident matching behind it)
        self._bias: dict[str, tuple[float, float]] = {}
        self._last_update_ns: int | None = None
        self.counters = {'sightings': 0, 'sightings_unfused': 0, 'updates': 0}

    # --- inputs ---------------------------------------------------------------------------
    def add_sighting(self, beacon: str, stamp_ns: int, rssi_dbm: float, tx_power_dbm: float,
                     distance_m: float = math.nan) -> bool:
        """
        Add one sighting (raw RSSI and the TxPower it was ranged with).

        Returns False (counted) for a beacon that is not fused (unknown, not configured).
        """
        worker = self.registry.lookup(beacon)
        if worker is None and not self.cfg.fuse_unknown_beacons:
            self.counters['sightings_unfused'] += 1
            return False
        if not (math.isfinite(rssi_dbm) and math.isfinite(tx_power_dbm)):
            self.counters['sightings_unfused'] += 1
            return False
        s = self._beacons.get(beacon)
        if s is None:
            s = self._beacons[beacon] = _BeaconSeries(worker)
        s.t.append(int(stamp_ns))
        s.rss.append(float(rssi_dbm))
        s.tx.append(float(tx_power_dbm))
        s.distance_m = distance_m
        self.counters['sightings'] += 1
        if self._last_sighting_ns is None or stamp_ns > self._last_sighting_ns:
            self._last_sighting_ns = int(stamp_ns)
        return True

    def _add_tracks(self, tracks: Sequence[TrackObs], stamp_ns: int,
                    antenna_xy: tuple[float, float]) -> None:
        dz = self.cfg.antenna_height_above_beacon_m
        ax, ay = antenna_xy
        for tr in tracks:
            s = self._tracks.get(tr.track_id)
            if s is None:
                s = self._tracks[tr.track_id] = _TrackSeries()
            if s.t and stamp_ns <= s.t[-1]:
                continue  # repeated or out-of-order revolution
            s.t.append(int(stamp_ns))
            s.d.append(math.sqrt((tr.x_m - ax) ** 2 + (tr.y_m - ay) ** 2 + dz * dz))
            s.cls = tr.object_class

    def _trim(self, stamp_ns: int, live: set[int]) -> None:
        horizon = stamp_ns - int((self.cfg.window_s + 1.0) * 1e9)
        for tid in list(self._tracks):
            if tid not in live:
                del self._tracks[tid]  # the tracker ended it: its history means nothing now
                continue
            s = self._tracks[tid]
            while s.t and s.t[0] < horizon:
                s.t.popleft()
                s.d.popleft()
        for key in list(self._beacons):
            s = self._beacons[key]
            while s.t and s.t[0] < horizon:
                s.t.popleft()
                s.rss.popleft()
                s.tx.popleft()
            if not s.t:
                del self._beacons[key]

    # --- scoring --------------------------------------------------------------------------
    def _beacon_window(self, s: _BeaconSeries, stamp_ns: int) -> tuple[np.ndarray, ...]:
        t = np.fromiter(s.t, np.int64, len(s.t))
        keep = (t >= stamp_ns - int(self.cfg.window_s * 1e9)) & (t <= stamp_ns)
        return (t[keep], np.fromiter(s.rss, float, len(s.rss))[keep],
                np.fromiter(s.tx, float, len(s.tx))[keep])

    def _n_eff(self, t: np.ndarray) -> float:
        if t.size == 0:
            return 0.0
        span_s = (t[-1] - t[0]) * 1e-9
        return float(min(t.size, 1.0 + span_s / self.cfg.decorrelation_s))

    def score(self, t: np.ndarray, rss: np.ndarray, tx: np.ndarray,
              track: _TrackSeries, prior: tuple[float, float] = (0.0, 0.0)) -> PairScore | None:
        """Fit of a beacon window to a track; None without enough co-observation."""
        cfg = self.cfg
        tt = np.fromiter(track.t, np.int64, len(track.t))
        if tt.size < 2:
            return None
        inside = (t >= tt[0]) & (t <= tt[-1])
        if not inside.any():
            return None
        t_in = t[inside]
        j = np.clip(np.searchsorted(tt, t_in), 1, tt.size - 1)
        ok = (tt[j] - tt[j - 1]) * 1e-9 <= cfg.track_max_gap_s
        if ok.sum() < cfg.min_samples:
            return None
        t_ok = t_in[ok]
        if (t_ok[-1] - t_ok[0]) * 1e-9 < cfg.min_overlap_s:
            return None
        d = np.interp(t_ok.astype(float), tt.astype(float), np.fromiter(track.d, float))
        predicted = tx[inside][ok] - 10.0 * cfg.path_loss_exponent * np.log10(
            np.maximum(d, 0.1))
        r = rss[inside][ok] - predicted
        n_eff = self._n_eff(t_ok)
        # MAP bias under N(mu, sigma_b^2) with the median as the robust location; mu/sigma_b
        # are the tag's learned bias once it has been matched for a while, else 0 / wide.
        mu, learned_s = prior
        w = min(learned_s / self.cfg.bias_learning_s, 1.0)
        sigma_b = cfg.bias_sigma_db + w * (cfg.learned_bias_sigma_db - cfg.bias_sigma_db)
        shrink = n_eff / (n_eff + (cfg.rssi_sigma_db / sigma_b) ** 2)
        bias = mu + (float(np.median(r)) - mu) * shrink
        loss = np.minimum(huber((r - bias) / cfg.rssi_sigma_db, cfg.huber_k), cfg.loss_cap)
        # The bias prior's cost, spread over the samples so the mean stays per-sample.
        prior_cost = 0.5 * ((bias - mu) / sigma_b) ** 2 / n_eff
        return PairScore(int(r.size), float(loss.mean()) + prior_cost, bias)

    # --- the update -----------------------------------------------------------------------
    def update(self, tracks: Sequence[TrackObs], stamp_ns: int,
               antenna_xy: tuple[float, float] = (0.0, 0.0)) -> FusionResult:
        """Fuse at one revolution: ``tracks`` stamped ``stamp_ns``, antenna in odom."""
        cfg = self.cfg
        self.counters['updates'] += 1
        self._add_tracks(tracks, stamp_ns, antenna_xy)
        self._trim(stamp_ns, {t.track_id for t in tracks})
        ids = [t.track_id for t in tracks]
        stale_all = (self._last_sighting_ns is None
                     or (stamp_ns - self._last_sighting_ns) * 1e-9 > cfg.sightings_stale_s)
        timeout_ns = int(cfg.beacon_timeout_s * 1e9)
        live_beacons = sorted(k for k, s in self._beacons.items()
                              if s.t and stamp_ns - s.t[-1] <= timeout_ns)
        # Held matches whose beacon went silent: the track's identity is STALE (until it is
        # matched again or the track ends).
        for b, tid in self._held.items():
            if b not in live_beacons:
                self._silent[tid] = b
        self._silent = {t: b for t, b in self._silent.items() if t in self._tracks}
        stale_tracks = set(self._silent)
        hold_ns = int(cfg.switch_hold_s * 1e9)
        self._released = {k: v for k, v in self._released.items() if stamp_ns - v < hold_ns}
        blocked_beacons = {b for b, _ in self._released}
        blocked_tracks = {t for _, t in self._released}
        for b in [b for b, tid in self._held.items()
                  if tid not in self._tracks or b not in self._beacons]:
            del self._held[b]
        cand_tracks = [t.track_id for t in tracks if t.object_class in cfg.candidate_classes]
        nb, nk = len(live_beacons), len(cand_tracks)
        cost = np.full((nb, nk + nb), _BIG)
        n_eff = np.zeros(nb)
        fits = np.zeros((nb, nk), bool)
        biases = np.zeros((nb, nk))
        for i, key in enumerate(live_beacons):
            t, rss, tx = self._beacon_window(self._beacons[key], stamp_ns)
            n_eff[i] = self._n_eff(t)
            cost[i, nk + i] = cfg.no_track_cost  # "this beacon has no track"
            prior = self._bias.get(key, (0.0, 0.0))
            for j, tid in enumerate(cand_tracks):
                sc = self.score(t, rss, tx, self._tracks[tid], prior)
                if sc is None or sc.mean_loss > cfg.max_cost:
                    continue
                fits[i, j] = True
                biases[i, j] = sc.bias_db
                c = sc.mean_loss
                if self._held.get(key) == tid:
                    c -= cfg.hold_bonus_llr
                cost[i, j] = c
        status: dict[int, Identity] = {}
        beacon_status: dict[str, str] = {}
        if nb:
            rows, cols = linear_sum_assignment(cost)
            best = cost[rows, cols].sum()
            matched: dict[str, int] = {}
            ambiguous_beacons: set[int] = set()
            unassigned: list[int] = []
            for i, j in zip(rows, cols):
                key = live_beacons[i]
                if j >= nk:
                    unassigned.append(i)
                    continue
                forbidden = cost.copy()
                forbidden[i, j] = _BIG
                r2, c2 = linear_sum_assignment(forbidden)
                # Per-sample cost difference x this beacon's independent samples: an LLR.
                margin = float(forbidden[r2, c2].sum() - best) * n_eff[i]
                tid = cand_tracks[j]
                held = self._held.get(key) == tid
                switching = not held and (key in blocked_beacons or tid in blocked_tracks)
                if margin >= (cfg.keep_llr if held else cfg.match_llr) and not switching:
                    matched[key] = tid
                    self._learn_bias(key, float(biases[i, j]), stamp_ns)
                    conf = 1.0 / (1.0 + math.exp(-min(margin, 50.0)))
                    w = self._beacons[key].worker
                    status[tid] = Identity(tid, contract.IDENTITY_MATCHED, conf, key, w)
                else:
                    ambiguous_beacons.add(i)
                    beacon_status[key] = contract.IDENTITY_AMBIGUOUS
            # A beacon left without a track is AMBIGUOUS only if it fits a track that no
            # other beacon holds confidently; otherwise its worker is simply not tracked.
            taken = set(matched.values())
            for i in unassigned:
                free = [j for j in np.flatnonzero(fits[i]) if cand_tracks[j] not in taken]
                if free:
                    ambiguous_beacons.add(i)
                    beacon_status[live_beacons[i]] = contract.IDENTITY_AMBIGUOUS
                else:
                    beacon_status[live_beacons[i]] = contract.IDENTITY_NO_CANDIDATE
            for i in ambiguous_beacons:
                for j in np.flatnonzero(fits[i]):
                    tid = cand_tracks[j]
                    if tid not in status:
                        status[tid] = Identity(tid, contract.IDENTITY_AMBIGUOUS, 0.0)
            for b, tid in self._held.items():
                if matched.get(b) != tid:
                    self._released[(b, tid)] = stamp_ns
            for b, tid in matched.items():
                self._silent.pop(tid, None)
            self._held = matched
        else:
            self._held = {}
        self._last_update_ns = stamp_ns
        result_tracks: dict[int, Identity] = {}
        for tid in ids:
            if stale_all or (tid in stale_tracks and tid not in status):
                result_tracks[tid] = Identity(tid, contract.IDENTITY_STALE, 0.0)
            elif tid in status:
                result_tracks[tid] = status[tid]
            else:
                result_tracks[tid] = Identity(tid, contract.IDENTITY_NO_CANDIDATE, 0.0)
        reports = []
        for key, s in self._beacons.items():
            if key in self._held:
                continue
            st = beacon_status.get(key, contract.IDENTITY_STALE)
            reports.append(BeaconReport(key, st, s.distance_m, s.t[-1], s.worker))
        return FusionResult(stamp_ns, result_tracks, reports)

    def _learn_bias(self, beacon: str, bias_db: float, stamp_ns: int) -> None:
        dt = 0.0 if self._last_update_ns is None else max(
            0.0, min((stamp_ns - self._last_update_ns) * 1e-9, 1.0))
        mu, seconds = self._bias.get(beacon, (bias_db, 0.0))
        a = min(dt / max(seconds + dt, 1e-9), dt / self.cfg.bias_learning_s) if dt else 0.0
        self._bias[beacon] = (mu + a * (bias_db - mu), min(seconds + dt, 1e6))

    def matches(self) -> dict[str, int]:
        """Current beacon -> track matches."""
        return dict(self._held)


def tracks_from_rows(rows: Iterable[tuple[int, float, float, str]]) -> list[TrackObs]:
    """TrackObs from (id, x, y, class) rows (offline evaluation helper)."""
    return [TrackObs(int(i), float(x), float(y), str(c)) for i, x, y, c in rows]
