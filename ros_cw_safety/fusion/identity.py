"""
Which worker is which track: iBeacon RSSI series matched to LiDAR tracks (pure core).

The companion paper links each beacon UUID to a LiDAR track by pattern matching of the
temporal distance series. Here that matching is a likelihood ratio under the known channel
model, for every (beacon, track) pair over a sliding window:

* **"this track is the beacon's worker"**: each sighting's RSSI is
  ``TxPower - 10 n log10(d) + bias + e`` with ``d`` the track's distance to the receiver
  antenna (moved with the machine by odometry) at the receive time, fading
  ``e ~ N(0, rssi_sigma_db)``, the body between tag and antenna or not (a two-component
  mixture, 0 or ``-body_loss_db``, no heading model) and rare deep dips (a broad outlier
  component); the tag's bias ``~ N(bias_prior_db, bias_sigma_db)`` is marginalised on a grid.
* **"the beacon's worker is not among the tracks"**: the same per-sighting channel, but the
  level follows the worker's unknown distance: uniform in area between
  ``untracked_min_m`` and ``untracked_max_m`` at first, then a random walk of
  ``untracked_drift_db`` per sqrt(s) (a person walking) — the marginal likelihood of an
  unseen worker, by an exact forward pass on a level grid. A track wins by predicting the
  level *and* the changes better than "somewhere, walking anyhow"; a free-fitted level and
  trend would explain every straight walk and is not used.

The log-likelihood ratios (plus ``tagged_track_llr``, the prior odds that a tracked person
carries a tag) go into one joint assignment (Hungarian on minus the LLR, one "not tracked"
column per beacon; a track may stay untagged). Each assigned pair's margin is how much
less likely the best assignment *without* that pair is: a log posterior odds. MATCHED needs
``match_llr`` (3.0: 95 %); a held match is kept down to ``keep_llr`` with a
``hold_bonus_llr`` in the assignment, so labels do not flip on noise, and a label change
always passes through AMBIGUOUS (``switch_hold_s``) — never a guess.

Per track the result is MATCHED (worker, confidence = posterior of the margin), AMBIGUOUS (a
beacon could be this track but not decisively), NO_CANDIDATE (no fused beacon fits: an
untagged person or a non-person), or STALE (no sighting at all for ``sightings_stale_s``,
or its matched beacon went silent). Beacons without a track are reported too (worker
occluded or out of the LiDAR's view).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety.ble.registry import Worker, WorkerRegistry
from ros_cw_safety.config import meta, validate
from scipy.optimize import linear_sum_assignment
from scipy.special import logsumexp

_BIG = 1e12
_LN10_20 = 20.0 / math.log(10.0)


@dataclass(frozen=True)
class FusionConfig:
    """Identity fusion."""

    window_s: float = field(default=30.0, metadata=meta(
        'Sliding window of the distance-series matching.', min=2.0, max=120.0))
    min_samples: int = field(default=3, metadata=meta(
        'Sightings a pair needs in the window before it is a candidate.', min=2))
    min_overlap_s: float = field(default=2.0, metadata=meta(
        'Time span of co-observation a pair needs before it is a candidate.', min=0.0))
    path_loss_exponent: float = field(default=2.0, metadata=meta(
        'n of RSS = TxPower - 10 n log10(d) (the paper: 2).', min=1.0, max=6.0))
    rssi_sigma_db: float = field(default=4.5, metadata=meta(
        'Per-advertisement RSSI fading (Gaussian, dB).', min=0.5, max=20.0))
    body_loss_db: float = field(default=8.0, metadata=meta(
        'Body blocking of a tag worn on the body when the worker faces away from the antenna '
        '(second mixture component; 0: not modelled).', min=0.0, max=30.0))
    blocked_prob: float = field(default=0.5, metadata=meta(
        'Prior share of sightings through the body.', min=0.0, max=1.0))
    outlier_prob: float = field(default=0.05, metadata=meta(
        'Share of sightings that fit no model (deep fades, reflections).', min=0.0, max=0.5))
    outlier_span_db: float = field(default=60.0, metadata=meta(
        'Span of RSSI an outlier may take (its density is 1/span).', min=5.0, max=200.0))
    bias_prior_db: float = field(default=0.0, metadata=meta(
        'Expected offset of a tag\'s RSSI from the model (calibration).', min=-30.0, max=30.0))
    bias_sigma_db: float = field(default=2.0, metadata=meta(
        'Spread of a tag\'s offset (calibration error, how it is worn): prior of the bias, '
        'marginalised.', min=0.1, max=20.0))
    untracked_min_m: float = field(default=2.0, metadata=meta(
        'Nearest distance to the antenna an untracked worker is expected at.', min=0.1))
    untracked_max_m: float = field(default=40.0, metadata=meta(
        'Farthest distance a worker is heard from (uniform in area in between).', min=1.0))
    untracked_drift_db: float = field(default=1.5, metadata=meta(
        'Random-walk spread of an untracked worker\'s level per sqrt(s) (dB; a worker '
        'walking 1 m/s at 10 m changes it ~0.9 dB/s).', min=0.01, max=20.0))
    tagged_track_llr: float = field(default=1.0, metadata=meta(
        'Prior log-odds that a tracked person carries one of the beacons.',
        min=-10.0, max=20.0))
    decorrelation_s: float = field(default=0.5, metadata=meta(
        'Sightings closer than this are not independent evidence (fading lasts).',
        min=0.01, max=10.0))
    match_llr: float = field(default=3.0, metadata=meta(
        'Log posterior odds of a pair over the best alternative to declare a new MATCHED '
        '(3.0: 95 %).', min=0.1))
    keep_llr: float = field(default=1.0, metadata=meta(
        'Odds down to which an existing match is kept (hysteresis).', min=0.0))
    hold_bonus_llr: float = field(default=1.5, metadata=meta(
        'Log-likelihood bonus of the currently matched pair in the assignment.', min=0.0))
    lost_track_bonus_llr: float = field(default=3.0, metadata=meta(
        'Bonus of "not tracked" for a beacon whose matched track just ended (the worker is '
        'most likely still there, occluded or out of view), decaying over lost_track_s.',
        min=0.0))
    lost_track_s: float = field(default=20.0, metadata=meta(
        'How long the lost-track bonus lasts.', min=0.0))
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
    antenna_height_above_beacon_m: float = field(default=1.5, metadata=meta(
        'Height of the receiver antenna above the tags (cab roof ~2.6 m, tags at hip height).',
        min=-10.0, max=20.0))
    candidate_classes: tuple[str, ...] = field(default=('worker', 'unknown'), metadata=meta(
        'Track classes that may carry a worker identity.'))
    fuse_unknown_beacons: bool = field(default=False, metadata=meta(
        'Also fuse iBeacons that are not in the worker registry.'))

    def __post_init__(self) -> None:
        validate(self)
        from ros_cw_safety.errors import ConfigError

        if self.keep_llr > self.match_llr:
            raise ConfigError('keep_llr: must be <= match_llr')
        if self.untracked_max_m <= self.untracked_min_m:
            raise ConfigError('untracked_max_m: must be > untracked_min_m')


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
    """Fit of one beacon's window to one track's distance series."""

    n: int  # co-observed sightings
    bias_db: float  # posterior mean of the tag's bias
    # log-likelihood ratio (nats) of "this track is the beacon's worker" against "the
    # worker is not tracked", over the co-observed sightings: > 0 favours the track
    llr: float


class _BeaconSeries:
    __slots__ = ('t', 'rss', 'tx', 'distance_m', 'worker')

    def __init__(self, worker: Worker | None) -> None:
        self.t: deque[int] = deque()
        self.rss: deque[float] = deque()
        self.tx: deque[float] = deque()
        self.distance_m = math.nan
        self.worker = worker


class _TrackSeries:
    __slots__ = ('t', 'xy', 'cls', '_arrays')

    def __init__(self) -> None:
        self.t: deque[int] = deque()
        self.xy: deque[tuple[float, float, float, float]] = deque()  # track x, y; antenna x, y
        self.cls = 'unknown'
        self._arrays: tuple[np.ndarray, np.ndarray] | None = None

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(stamps (N,) int64, [x, y, antenna x, antenna y] (N, 4)), cached until changed."""
        if self._arrays is None or self._arrays[0].size != len(self.t):
            self._arrays = (np.fromiter(self.t, np.int64, len(self.t)),
                            np.array(self.xy, float).reshape(-1, 4))
        return self._arrays


def _log_mixture(x: np.ndarray, cfg: FusionConfig) -> np.ndarray:
    """
    Log-density of RSSI residuals ``x`` (dB, observed minus the unblocked model level).

    Fading N(0, sigma) around either the clear or the body-blocked level, or an outlier.
    """
    s = cfg.rssi_sigma_db
    c = -0.5 * math.log(2 * math.pi * s * s)
    p_b = cfg.blocked_prob if cfg.body_loss_db > 0.0 else 0.0
    z0 = x / s
    z1 = (x + cfg.body_loss_db) / s
    lo = math.log(max(cfg.outlier_prob, 1e-12) / cfg.outlier_span_db)
    comps = [c + math.log(max(1.0 - cfg.outlier_prob, 1e-12)) + math.log(max(1 - p_b, 1e-12))
             - 0.5 * z0 * z0, np.full_like(x, lo)]
    if p_b > 0.0:
        comps.append(c + math.log(max(1.0 - cfg.outlier_prob, 1e-12)) + math.log(p_b)
                     - 0.5 * z1 * z1)
    return np.logaddexp.reduce(np.stack(comps), axis=0)


class IdentityFusion:
    """Beacon RSSI series x track distance series -> identities (no ROS, no clock)."""

    def __init__(self, cfg: FusionConfig | None = None,
                 registry: WorkerRegistry | None = None) -> None:
        self.cfg = cfg = cfg or FusionConfig()
        self.registry = registry or WorkerRegistry()
        self._beacons: dict[str, _BeaconSeries] = {}
        self._tracks: dict[int, _TrackSeries] = {}
        self._held: dict[str, int] = {}  # beacon -> track of the current match
        self._silent: dict[int, str] = {}  # track -> its matched beacon that went silent
        self._released: dict[tuple[str, int], int] = {}  # ended match -> end stamp
        self._score_cache: dict[tuple[str, int], tuple[tuple, PairScore | None]] = {}
        self._untracked_cache: dict[tuple[str, int, int, int], float] = {}
        self._lost: dict[str, int] = {}  # beacon -> when its matched track ended
        self._last_sighting_ns: int | None = None
        self._last_update_ns: int | None = None
        self.counters = {'sightings': 0, 'sightings_unfused': 0, 'updates': 0}
        # Bias grid (dB) and its Gaussian prior (log weights, normalised on the grid).
        half = 4.0 * cfg.bias_sigma_db
        step = min(0.5, cfg.bias_sigma_db / 2.0)
        self._bias_grid = cfg.bias_prior_db + np.arange(-half, half + 1e-9, step)
        lp = -0.5 * ((self._bias_grid - cfg.bias_prior_db) / cfg.bias_sigma_db) ** 2
        self._bias_logprior = lp - logsumexp(lp)
        # Level grid of an untracked worker (unblocked RSSI - TxPower, dB, bias included)
        # and its prior: distance uniform in area between min and max (p(d) ~ d, so
        # p(level) ~ d^2), blurred by the tag's bias.
        dz = cfg.antenna_height_above_beacon_m
        n10 = 10.0 * cfg.path_loss_exponent
        lv_hi = -n10 * math.log10(math.hypot(cfg.untracked_min_m, dz))
        lv_lo = -n10 * math.log10(math.hypot(cfg.untracked_max_m, dz))
        pad = 2.0 * cfg.bias_sigma_db
        self._levels = np.arange(lv_lo - pad, lv_hi + pad + 1e-9, 1.0)
        d = 10.0 ** (-self._levels / n10)
        inside = (self._levels >= lv_lo) & (self._levels <= lv_hi)
        prior = np.where(inside, d * d, 0.0)
        kern = np.exp(-0.5 * ((self._levels[:, None] - self._levels[None, :])
                              / cfg.bias_sigma_db) ** 2)
        prior = kern @ prior
        self._level_prior = prior / prior.sum()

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
        ax, ay = antenna_xy
        for tr in tracks:
            s = self._tracks.get(tr.track_id)
            if s is None:
                s = self._tracks[tr.track_id] = _TrackSeries()
            if s.t and stamp_ns <= s.t[-1]:
                continue  # repeated or out-of-order revolution
            s.t.append(int(stamp_ns))
            s.xy.append((tr.x_m, tr.y_m, ax, ay))
            s._arrays = None
            s.cls = tr.object_class

    def _trim(self, stamp_ns: int, live: set[int]) -> None:
        horizon = stamp_ns - int((self.cfg.window_s + 1.0) * 1e9)
        for tid in list(self._tracks):
            if tid not in live:
                del self._tracks[tid]
                for k in [k for k in self._score_cache if k[1] == tid]:
                    del self._score_cache[k]  # the tracker ended it: its history means nothing now
                continue
            s = self._tracks[tid]
            while s.t and s.t[0] < horizon:
                s.t.popleft()
                s.xy.popleft()
                s._arrays = None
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

    def _weights(self, t: np.ndarray) -> np.ndarray:
        """Evidence weight per sighting: one closer than decorrelation_s counts less."""
        w = np.ones(t.size)
        if t.size > 1:
            w[1:] = np.minimum(np.diff(t) * 1e-9 / self.cfg.decorrelation_s, 1.0)
        return w

    def path_loss_db(self, tt: np.ndarray, xy: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Path loss (dB) the track predicts at sighting times ``t``."""
        cfg = self.cfg
        tf, ts = tt.astype(float), t.astype(float)
        x, y = np.interp(ts, tf, xy[:, 0]), np.interp(ts, tf, xy[:, 1])
        ax, ay = np.interp(ts, tf, xy[:, 2]), np.interp(ts, tf, xy[:, 3])
        dz = cfg.antenna_height_above_beacon_m
        d = np.sqrt((x - ax) ** 2 + (y - ay) ** 2 + dz * dz)
        return 10.0 * cfg.path_loss_exponent * np.log10(np.maximum(d, 0.1))

    def _co_observed(self, t: np.ndarray, track: _TrackSeries) -> np.ndarray | None:
        """Mask of the sightings a track covers (no long gap), None if too few."""
        cfg = self.cfg
        tt, _ = track.arrays()
        if tt.size < 2:
            return None
        inside = (t >= tt[0]) & (t <= tt[-1])
        if inside.sum() < cfg.min_samples:
            return None
        j = np.clip(np.searchsorted(tt, t), 1, tt.size - 1)
        ok = inside & ((tt[j] - tt[j - 1]) * 1e-9 <= cfg.track_max_gap_s)
        if ok.sum() < cfg.min_samples:
            return None
        t_ok = t[ok]
        if (t_ok[-1] - t_ok[0]) * 1e-9 < cfg.min_overlap_s:
            return None
        return ok

    def track_loglik(self, t: np.ndarray, r: np.ndarray, w: np.ndarray,
                     track: _TrackSeries) -> tuple[float, float]:
        """(log-likelihood, posterior mean bias) of ``r`` = RSSI - TxPower under a track."""
        tt, xy = track.arrays()
        x = r + self.path_loss_db(tt, xy, t)  # residual before the bias
        ll = (w[:, None] * _log_mixture(x[:, None] - self._bias_grid[None, :], self.cfg)
              ).sum(axis=0) + self._bias_logprior
        tot = float(logsumexp(ll))
        post = np.exp(ll - tot)
        return tot, float(post @ self._bias_grid)

    def untracked_loglik(self, t: np.ndarray, r: np.ndarray, w: np.ndarray) -> float:
        """
        Log marginal likelihood of ``r`` if the worker is nowhere among the tracks.

        Forward pass of a hidden level on a grid: prior uniform in area, random walk of
        ``untracked_drift_db`` per sqrt(s) between sightings, the same channel mixture.
        """
        cfg = self.cfg
        lv = self._levels
        emis = w[:, None] * _log_mixture(r[:, None] - lv[None, :], cfg)
        dt = np.diff(t.astype(float)) * 1e-9
        diff2 = (lv[:, None] - lv[None, :]) ** 2
        alpha = self._level_prior.copy()
        total = 0.0
        for k in range(r.size):
            if k:
                s2 = cfg.untracked_drift_db ** 2 * max(dt[k - 1], 1e-3) + 0.05
                kern = np.exp(-0.5 * diff2 / s2)
                kern /= kern.sum(axis=0, keepdims=True)
                alpha = kern @ alpha
            e = emis[k]
            m = float(e.max())
            alpha = alpha * np.exp(e - m)
            s = float(alpha.sum())
            if s <= 0.0:
                return -_BIG
            total += math.log(s) + m
            alpha /= s
        return total

    def score(self, t: np.ndarray, rss: np.ndarray, tx: np.ndarray,
              track: _TrackSeries, beacon: str = '') -> PairScore | None:
        """LLR of a beacon window against a track; None without enough co-observation."""
        ok = self._co_observed(t, track)
        if ok is None:
            return None
        t_ok, r = t[ok], rss[ok] - tx[ok]
        w = self._weights(t_ok)
        ll_t, bias = self.track_loglik(t_ok, r, w, track)
        return PairScore(int(r.size), bias, ll_t - self._untracked(beacon, t_ok, r, w))

    def _untracked(self, beacon: str, t: np.ndarray, r: np.ndarray,
                   w: np.ndarray) -> float:
        # A beacon's sightings only grow in time order: first, last and count name a subset.
        key = (beacon, int(t[0]), int(t[-1]), int(t.size))
        hit = self._untracked_cache.get(key)
        if hit is None:
            hit = self._untracked_cache[key] = self.untracked_loglik(t, r, w)
        return hit

    def _cached_score(self, key: str, tid: int, t: np.ndarray, rss: np.ndarray,
                      tx: np.ndarray) -> PairScore | None:
        """
        :meth:`score`, reused while the window did not change.

        A pair's score only depends on the track at the sighting times, so once the track
        runs past the last sighting it is final.
        """
        track = self._tracks[tid]
        tt, _ = track.arrays()
        if t.size == 0 or tt.size == 0:
            return None
        k = (int(t[0]), int(t[-1]), int(t.size), int(tt[0]))
        hit = self._score_cache.get((key, tid))
        if hit is not None and hit[0] == k:
            return hit[1]
        sc = self.score(t, rss, tx, track, key)
        if tt[-1] >= t[-1]:
            self._score_cache[(key, tid)] = (k, sc)
        return sc

    # --- the update -----------------------------------------------------------------------
    def update(self, tracks: Sequence[TrackObs], stamp_ns: int,
               antenna_xy: tuple[float, float] = (0.0, 0.0)) -> FusionResult:
        """Fuse at one revolution: ``tracks`` stamped ``stamp_ns``, antenna in odom."""
        cfg = self.cfg
        self.counters['updates'] += 1
        self._add_tracks(tracks, stamp_ns, antenna_xy)
        self._trim(stamp_ns, {t.track_id for t in tracks})
        horizon = stamp_ns - int(cfg.window_s * 1e9)
        self._untracked_cache = {k: v for k, v in self._untracked_cache.items()
                                 if k[1] >= horizon}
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
        for b, tid in list(self._held.items()):
            if tid not in self._tracks or b not in self._beacons:
                del self._held[b]
                if tid not in self._tracks:
                    self._lost[b] = stamp_ns  # the worker left the view or is occluded
        lost_ns = int(cfg.lost_track_s * 1e9)
        self._lost = {b: v for b, v in self._lost.items() if stamp_ns - v < lost_ns}
        cand_tracks = [t.track_id for t in tracks if t.object_class in cfg.candidate_classes]
        nb, nk = len(live_beacons), len(cand_tracks)
        # Costs: minus the log posterior odds of each pair against "beacon not tracked,
        # track untagged" (the right block: 0 unless the beacon's track just ended); the
        # assignment maximises the joint posterior.
        cost = np.full((nb, nk + nb), _BIG)
        pair_llr = np.full((nb, nk), -_BIG)
        for i, key in enumerate(live_beacons):
            t, rss, tx = self._beacon_window(self._beacons[key], stamp_ns)
            lost = self._lost.get(key)
            cost[i, nk + i] = 0.0 if lost is None else -cfg.lost_track_bonus_llr * (
                1.0 - (stamp_ns - lost) / max(lost_ns, 1))
            for j, tid in enumerate(cand_tracks):
                sc = self._cached_score(key, tid, t, rss, tx)
                if sc is None:
                    continue
                pair_llr[i, j] = sc.llr + cfg.tagged_track_llr
                cost[i, j] = -pair_llr[i, j] - (cfg.hold_bonus_llr
                                                if self._held.get(key) == tid else 0.0)
        # A track MATCHED to beacon B stays B's while B's own evidence for it holds: another
        # beacon fitting it slightly better (a lost worker's beacon, say) cannot take it.
        col = {tid: j for j, tid in enumerate(cand_tracks)}
        row = {key: i for i, key in enumerate(live_beacons)}
        for b, tid in self._held.items():
            i, j = row.get(b), col.get(tid)
            if i is not None and j is not None and pair_llr[i, j] > 0.0:
                keep = cost[i, j]
                cost[:, j] = _BIG
                cost[i, j] = keep
        fits = pair_llr > 0.0
        status: dict[int, Identity] = {}
        beacon_status: dict[str, str] = {}
        if nb:
            rows, cols = linear_sum_assignment(cost)
            best = cost[rows, cols].sum()
            matched: dict[str, int] = {}
            ambiguous_beacons: set[int] = set()
            unassigned: list[int] = []
            for i, j in zip(rows, cols, strict=True):
                key = live_beacons[i]
                if j >= nk:
                    unassigned.append(i)
                    continue
                forbidden = cost.copy()
                forbidden[i, j] = _BIG
                r2, c2 = linear_sum_assignment(forbidden)
                # How much less likely the best explanation without this pair is.
                margin = float(forbidden[r2, c2].sum() - best)
                tid = cand_tracks[j]
                held = self._held.get(key) == tid
                switching = not held and (key in blocked_beacons or tid in blocked_tracks)
                if margin >= (cfg.keep_llr if held else cfg.match_llr) and not switching:
                    matched[key] = tid
                    self._lost.pop(key, None)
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
            for tid in matched.values():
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

    def matches(self) -> dict[str, int]:
        """Current beacon -> track matches."""
        return dict(self._held)


def tracks_from_rows(rows: Iterable[tuple[int, float, float, str]]) -> list[TrackObs]:
    """TrackObs from (id, x, y, class) rows (offline evaluation helper)."""
    return [TrackObs(int(i), float(x), float(y), str(c)) for i, x, y, c in rows]
