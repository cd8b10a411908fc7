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
   that the track and every other candidate of the beacon are AMBIGUOUS — never a guess;
5. a new MATCHED also needs the track's predicted RSSI to have moved by ``min_trend_db`` in
   the window (a level alone fits any track at that distance: an untagged visitor standing
   where a hidden tag stands would otherwise take its name); a pair whose window once spoke
   decisively against it stays penalised (``contradiction_memory_s``) after the window has
   slid past the evidence; and a track born where a matched track just ended inherits the
   label's prior (``handoff_llr``): the tracker re-acquired the same worker after an
   occlusion;
6. pairs of different ages must be comparable: every pair of a beacon is scored against one
   "not tracked" fit of the beacon's whole window (shared out per sighting), the sightings
   before a young track's birth are explained by the tracks that ended meanwhile (a chain of
   ended tracks, as good as the data allow) rather than by "not tracked", "not tracked"
   includes being hidden right behind a tracked person (that track's fit at the prior cost
   ``occluded_llr``: two beacons that fit one track are AMBIGUOUS on it), and a new MATCHED
   must beat every co-existing candidate track over their common time (a swap test).
   Without these, workers walking one behind the other, whose tracks break and are re-born,
   were named in a cycle by noise (crowded, tracker's 3 s occlusion hold).

Per track the result is MATCHED (worker, confidence = posterior odds of the margin),
AMBIGUOUS (a beacon could be this track but not decisively), NO_CANDIDATE (no fused beacon
fits: an untagged person or a non-person), or STALE (no sighting at all for
``sightings_stale_s``, or its matched beacon went silent). Beacons without a track are
reported too (worker occluded or out of the LiDAR's view).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections import deque
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from ros_cw_safety import contract
from ros_cw_safety.ble.registry import Worker, WorkerRegistry
from ros_cw_safety.config import meta, validate
from scipy.optimize import linear_sum_assignment

_BIG = 1e12
_GATED = 10.0  # nats remembered against a pair the gate rejected
_FACINGS = (0.0, 0.5, 1.0)  # body blocking of a standing worker whose facing is unknown


@dataclass(frozen=True)
class FusionConfig:
    """Identity fusion."""

    window_s: float = field(default=30.0, metadata=meta(
        'Sliding window of the distance-series matching.', min=2.0, max=120.0))
    min_samples: int = field(default=4, metadata=meta(
        'Sightings a pair needs in the window before it is a candidate.', min=2))
    min_overlap_s: float = field(default=2.5, metadata=meta(
        'Time span of co-observation a pair needs before it is a candidate.', min=0.0))
    path_loss_exponent: float = field(default=2.0, metadata=meta(
        'n of RSS = TxPower - 10 n log10(d) (the paper: 2).', min=1.0, max=6.0))
    rssi_sigma_db: float = field(default=5.0, metadata=meta(
        'Per-advertisement RSSI noise (fading, plus body blocking changing as the worker '
        'turns): scale of the robust loss.', min=0.5, max=20.0))
    body_loss_db: float = field(default=8.0, metadata=meta(
        'Body blocking of a tag worn in a front pocket when the worker faces away from the '
        'antenna (0: not modelled).', min=0.0, max=30.0))
    pocket_facing_deg: float = field(default=45.0, metadata=meta(
        'A worker with two tags wears one in each front pocket, facing this far outwards '
        'of his heading: the body shadows the one on the side away from the antenna '
        '(which tag is in which pocket is fitted). 0: both modelled as one tag in front.',
        min=0.0, max=90.0))
    walking_speed_mps: float = field(default=0.4, metadata=meta(
        'A track this fast is walking: its heading tells whether the body blocks the tag.',
        min=0.05))
    heading_window_s: float = field(default=2.0, metadata=meta(
        'Span of track positions the walking heading is taken over.', min=0.1, max=10.0))
    bias_prior_db: float = field(default=0.0, metadata=meta(
        'Expected offset of a tag\'s RSSI from the model (calibration), before it is learned.',
        min=-30.0, max=30.0))
    bias_sigma_db: float = field(default=3.0, metadata=meta(
        'Spread of a tag\'s offset (calibration error, how it is worn): prior of the bias.',
        min=0.1, max=20.0))
    learned_bias_sigma_db: float = field(default=1.5, metadata=meta(
        'Prior spread of a tag\'s bias once learned from its confident matches (a tag\'s '
        'calibration is its own: a beacon must not jump to a track that needs another bias).',
        min=0.1, max=20.0))
    bias_learning_s: float = field(default=30.0, metadata=meta(
        'Time constant of the per-tag bias learned while MATCHED.', min=1.0))
    huber_k: float = field(default=1.5, metadata=meta(
        'Huber threshold in sigmas: residuals beyond it count linearly.', min=0.5, max=10.0))
    max_cost: float = field(default=1.5, metadata=meta(
        'Gate: mean loss per sample above which a pair is no candidate (~0.45 = a perfect '
        'fit with Gaussian noise).', min=0.2, max=20.0))
    no_track_level_db: float = field(default=-24.0, metadata=meta(
        'RSSI - TxPower expected of a worker who is not tracked (somewhere around 10 m, '
        'half body-blocked): prior mean of the "not tracked" hypothesis.',
        min=-80.0, max=0.0))
    no_track_level_sigma_db: float = field(default=7.0, metadata=meta(
        'Spread of that level (anywhere on the site).', min=0.5, max=40.0))
    no_track_slope_db_per_s: float = field(default=0.5, metadata=meta(
        'Spread of that level\'s trend (a worker walking 1 m/s at 10 m: ~1 dB/s).',
        min=0.01, max=20.0))
    tagged_track_llr: float = field(default=2.0, metadata=meta(
        'Prior log-odds that a tracked person carries one of the beacons (an untagged '
        'visitor is rarer than a tagged worker).', min=0.0, max=20.0))
    contradiction_memory_s: float = field(default=60.0, metadata=meta(
        'A pair whose window once spoke against it decisively (by match_llr or more) stays '
        'that unlikely, fading with this time constant: the window slides, but a track is '
        'one person for its whole life (a visitor who walked while a hidden tag stood still '
        'is not that tag once they stop).',
        min=0.0))
    decorrelation_s: float = field(default=0.5, metadata=meta(
        'Sightings closer than this are not independent evidence (shadowing lasts).',
        min=0.01, max=10.0))
    min_trend_db: float = field(default=3.0, metadata=meta(
        'A new MATCHED needs the track\'s predicted RSSI to have changed by this much over '
        'the window (walking to or from the antenna): a level alone is no identity, any '
        'track at that distance shares it (a hand-off needs none).', min=0.0))
    min_match_span_s: float = field(default=5.0, metadata=meta(
        'A late hand-off (born more than handoff_prompt_s after the match ended) is MATCHED '
        'only after this long of co-observed sightings on the new track: a few sightings of '
        'an unseen worker fit any young track at his distance (graph eval fixed_site: w2, '
        'climbing out of the pit unseen 16 s after his track ended, named w3\'s track 2.5 s '
        'after it reappeared from behind the truck as far from the antenna as w2 was).',
        min=0.0))
    match_llr: float = field(default=4.5, metadata=meta(
        'Log-likelihood margin over the best alternative to declare a new MATCHED.',
        min=0.1))
    keep_llr: float = field(default=1.0, metadata=meta(
        'Margin down to which an existing match is kept (hysteresis).', min=0.0))
    hold_bonus_llr: float = field(default=2.0, metadata=meta(
        'Log-likelihood bonus of the currently matched pair in the assignment.', min=0.0))
    lost_track_bonus_llr: float = field(default=3.0, metadata=meta(
        'Bonus of "not tracked" for a beacon whose matched track just ended (the worker is '
        'most likely still there, occluded or out of view), decaying over lost_track_s.',
        min=0.0))
    lost_track_s: float = field(default=20.0, metadata=meta(
        'How long the lost-track bonus lasts.', min=0.0))
    handoff_llr: float = field(default=5.0, metadata=meta(
        'Prior log-odds that a track born where a matched track ended (within '
        'handoff_radius_m plus handoff_speed_mps times the gap) is the same worker re-acquired '
        'by the tracker; decays to 0 over lost_track_s of gap (0: no hand-off).', min=0.0))
    handoff_radius_m: float = field(default=1.5, metadata=meta(
        'Distance from the end of a matched track within which a new track may be the same '
        'worker right away.', min=0.0))
    handoff_speed_mps: float = field(default=1.5, metadata=meta(
        'Walking speed an occluded worker may have covered distance at since the track ended.',
        min=0.0))
    handoff_prompt_s: float = field(default=3.0, metadata=meta(
        'A hand-off born within this long of the matched track\'s end continues the label '
        'at once; a later one first needs min_match_span_s of evidence on its new track.',
        min=0.0))
    handoff_coast_s: float = field(default=3.0, metadata=meta(
        'Time before its end that a track may already have been coasting unseen (the '
        "tracker's occlusion hold, tracking occlusion_hold_s): added to the gap of a "
        'hand-off.', min=0.0))
    shared_free_baseline: bool = field(default=True, metadata=meta(
        'Score every pair of a beacon against one "not tracked" fit of its whole window, '
        'shared out per sighting, rather than a fit of the pair\'s own span: a line fitted to '
        'a short span explains more than one fitted to the window, so a long track gained '
        'evidence over a young one from the baseline alone.'))
    occluded_llr: float = field(default=6.0, metadata=meta(
        'Prior cost (nats) of a beacon\'s worker being unseen right behind a tracked person '
        '(occluded by them: the beacon then fits that track as well as the track\'s own '
        'beacon would): one of the beacon\'s "not tracked" explanations. Two beacons fitting '
        'one track are then AMBIGUOUS on it, whichever fits better by noise; a lone match '
        'gains at most this margin over it (0: not modelled).', min=0.0))
    swap_test: bool = field(default=True, metadata=meta(
        'A new MATCHED also needs the beacon to fit its track better by match_llr than any '
        'other candidate track, over the time both tracks existed, counting the other '
        "track's beacon the other way round (a swap): evidence from before a competitor's "
        'birth compares the track with "not tracked" only, and two workers walking together '
        'are told apart by noise there.'))
    ghost_tracks: bool = field(default=True, metadata=meta(
        'Tracks that ended within the window still explain the sightings of their time: a '
        "beacon's evidence for a young track is weighed against its best chain of ended "
        'tracks before that track was born, not against "not tracked" (a file of workers '
        'whose tracks break and are re-born would otherwise be told apart by noise alone).'))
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
    mean_loss: float  # robust loss per sighting (~0.45 for a perfect fit)
    bias_db: float
    # negative log-likelihood ratio (nats) of "this track is the beacon's worker" against
    # "the worker is not tracked", over the co-observed sightings: < 0 favours the track
    cost: float
    # spread (dB) of the path loss the track predicts over the window: a flat series has no
    # pattern to match, only a level that any track at that distance shares
    trend_db: float = math.inf
    # time span of the co-observed sightings
    span_s: float = math.inf


class _BeaconSeries:
    """A worker's sightings, all of his tags merged in time order (``tag``: which one)."""

    __slots__ = ('t', 'rss', 'tx', 'tag', 'distance_m', 'worker')

    def __init__(self, worker: Worker | None) -> None:
        self.t: deque[int] = deque()
        self.rss: deque[float] = deque()
        self.tx: deque[float] = deque()
        self.tag: deque[int] = deque()
        self.distance_m = math.nan
        self.worker = worker

    def add(self, stamp_ns: int, rss: float, tx: float, tag: int) -> None:
        """Append a sighting; one older than the last (another tag's, late) is put in order."""
        if not self.t or stamp_ns >= self.t[-1]:
            i = len(self.t)
        else:
            i = bisect_right(self.t, stamp_ns)
        for q, v in ((self.t, stamp_ns), (self.rss, rss), (self.tx, tx), (self.tag, tag)):
            if i == len(q):
                q.append(v)
            else:
                q.insert(i, v)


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
        self._score_cache: dict[tuple[str, int], tuple[tuple, PairScore | None]] = {}
        # Ended tracks kept while their history is inside the window: track -> series
        self._ghosts: dict[int, _TrackSeries] = {}
        self._ghost_cache: dict[tuple[str, int], dict[tuple, PairScore | None]] = {}
        # span scores of the swap test: this update's and the previous one's
        self._span_memo: dict[tuple, PairScore | None] = {}
        self._span_memo_prev: dict[tuple, PairScore | None] = {}
        # per beacon: (window, baseline) and ghost chains by their exact inputs
        self._base_memo: dict[str, tuple[tuple, tuple[np.ndarray, np.ndarray]]] = {}
        self._chain_memo: dict[tuple, float] = {}
        self._chain_memo_prev: dict[tuple, float] = {}
        # "Not tracked" cost by its exact inputs (stamps + levels): the same for every track
        # that covers the same sightings of a beacon. This update's and the previous one's.
        self._free_memo: dict[bytes, float] = {}
        self._free_memo_prev: dict[bytes, float] = {}
        self._lost: dict[str, int] = {}  # beacon -> when its matched track ended
        self._lost_xy: dict[str, tuple[float, float]] = {}  # ... and where
        self._ended: dict[int, tuple[float, float]] = {}  # track ended this update -> last xy
        self._born: dict[int, tuple[int, float, float]] = {}  # track -> first stamp, x, y
        # (beacon, track) -> prior log-odds that the track is the beacon's worker re-acquired
        self._handoff: dict[tuple[str, int], float] = {}
        self._handoff_prompt: set[tuple[str, int]] = set()  # ... born right after the loss
        self._handoff_seen: set[tuple[str, int]] = set()
        self._contra: dict[tuple[str, int], tuple[float, int]] = {}  # pair -> (cost, stamp)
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

        A registered worker's beacons all feed one series, kept under his primary beacon
        (:attr:`Worker.beacon`): every tag he carries is evidence about the same person, and a
        worker whose one tag is lost or shadowed is still heard through the other.
        Returns False (counted) for a beacon that is not fused (unknown, not configured).
        """
        worker = self.registry.lookup(beacon)
        if worker is None and not self.cfg.fuse_unknown_beacons:
            self.counters['sightings_unfused'] += 1
            return False
        if not (math.isfinite(rssi_dbm) and math.isfinite(tx_power_dbm)):
            self.counters['sightings_unfused'] += 1
            return False
        key, tag = beacon, 0
        if worker is not None:
            key = worker.beacon
            tag = next(i for i, b in enumerate(worker.beacons) if b.key == beacon)
        s = self._beacons.get(key)
        if s is None:
            s = self._beacons[key] = _BeaconSeries(worker)
        s.add(int(stamp_ns), float(rssi_dbm), float(tx_power_dbm), tag)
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
                self._born[tr.track_id] = (int(stamp_ns), tr.x_m, tr.y_m)
            if s.t and stamp_ns <= s.t[-1]:
                continue  # repeated or out-of-order revolution
            s.t.append(int(stamp_ns))
            s.xy.append((tr.x_m, tr.y_m, ax, ay))
            s._arrays = None
            s.cls = tr.object_class

    def _trim(self, stamp_ns: int, live: set[int]) -> None:
        horizon = stamp_ns - int((self.cfg.window_s + 1.0) * 1e9)
        self._ended = {}
        for tid in list(self._tracks):
            if tid not in live:
                s = self._tracks.pop(tid)
                if s.xy:
                    self._ended[tid] = s.xy[-1][:2]
                    if (self.cfg.ghost_tracks and len(s.t) >= 2
                            and s.cls in self.cfg.candidate_classes):
                        self._ghosts[tid] = s
                self._born.pop(tid, None)
                for k in [k for k in self._handoff if k[1] == tid]:
                    del self._handoff[k]
                    self._handoff_prompt.discard(k)
                for k in [k for k in self._contra if k[1] == tid]:
                    del self._contra[k]
                for k in [k for k in self._score_cache if k[1] == tid]:
                    del self._score_cache[k]  # the tracker ended it: its history means nothing now
                continue
            s = self._tracks[tid]
            while s.t and s.t[0] < horizon:
                s.t.popleft()
                s.xy.popleft()
                s._arrays = None
        for gid in [g for g, s in self._ghosts.items() if s.t[-1] < horizon]:
            del self._ghosts[gid]
            for k in [k for k in self._ghost_cache if k[1] == gid]:
                del self._ghost_cache[k]
        for key in list(self._beacons):
            s = self._beacons[key]
            while s.t and s.t[0] < horizon:
                s.t.popleft()
                s.rss.popleft()
                s.tx.popleft()
                s.tag.popleft()
            if not s.t:
                del self._beacons[key]
                self._base_memo.pop(key, None)

    # --- scoring --------------------------------------------------------------------------
    def _beacon_window(self, s: _BeaconSeries, stamp_ns: int) -> tuple[np.ndarray, ...]:
        t = np.fromiter(s.t, np.int64, len(s.t))
        keep = (t >= stamp_ns - int(self.cfg.window_s * 1e9)) & (t <= stamp_ns)
        return (t[keep], np.fromiter(s.rss, float, len(s.rss))[keep],
                np.fromiter(s.tx, float, len(s.tx))[keep],
                np.fromiter(s.tag, np.int64, len(s.tag))[keep])

    def _weights(self, t: np.ndarray, tag: np.ndarray | None = None) -> np.ndarray:
        """
        Evidence weight per sighting: one closer than decorrelation_s counts less.

        Closer to the previous sighting *of the same tag*: two tags are two radios at two
        places on the body (own advertising instants, own multipath fading), so a sighting
        of each at once is two pieces of evidence.
        """
        w = np.ones(t.size)
        if t.size < 2:
            return w
        if tag is None or not tag.any():
            w[1:] = np.minimum(np.diff(t) * 1e-9 / self.cfg.decorrelation_s, 1.0)
            return w
        for k in np.unique(tag):
            i = np.flatnonzero(tag == k)
            if i.size > 1:
                w[i[1:]] = np.minimum(np.diff(t[i]) * 1e-9 / self.cfg.decorrelation_s, 1.0)
        return w

    def expected_loss_db(self, tt: np.ndarray, xy: np.ndarray, t: np.ndarray) -> np.ndarray:
        """
        Path loss + mean body loss (dB) the track predicts at sighting times ``t``.

        The tag is worn on the body: when the worker walks away from the machine the body is
        between tag and antenna (``body_loss_db``), walking towards it there is none; standing,
        the last walking heading is expected, and before any walking half of it.
        """
        loss, blocked, walking = self.channel(tt, xy, t)
        return loss + self.cfg.body_loss_db * blocked

    def channel(self, tt: np.ndarray, xy: np.ndarray, t: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        (path loss dB, body blocking 0..1, walking mask) the track predicts at times ``t``.

        Walking, the blocking follows from the heading; not walking, it is the last walking
        value (0.5 before any walking).
        """
        cfg = self.cfg
        loss, m = self._motion(tt, xy, t)
        if m is None:
            return loss, np.zeros_like(loss), np.ones(loss.shape, bool)
        vx, vy, dx, dy, speed = m
        to_rx = np.hypot(dx, dy)
        cos_off = (vx * dx + vy * dy) / np.maximum(speed * to_rx, 1e-9)
        off = np.arccos(np.clip(cos_off, -1.0, 1.0))
        u = np.clip((off - math.pi / 3) / (math.pi / 3), 0.0, 1.0)
        walking = speed >= cfg.walking_speed_mps
        blocked = np.where(walking, u * u * (3 - 2 * u), 0.5)
        # A worker who stopped most likely still faces the way they walked (until they walk
        # again); the relative bearing is kept, so the swinging antenna is accounted for.
        last = np.maximum.accumulate(np.where(walking, np.arange(t.size), -1))
        stopped = ~walking & (last >= 0)
        blocked[stopped] = blocked[last[stopped]]
        return loss, blocked, walking

    def _motion(self, tt: np.ndarray, xy: np.ndarray, t: np.ndarray
                ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        (path loss dB, (velocity x, y, track-to-antenna x, y, speed) or None) at times ``t``.

        None without body loss modelled.
        """
        cfg = self.cfg
        tf, ts = tt.astype(float), t.astype(float)
        x, y = np.interp(ts, tf, xy[:, 0]), np.interp(ts, tf, xy[:, 1])
        ax, ay = np.interp(ts, tf, xy[:, 2]), np.interp(ts, tf, xy[:, 3])
        dz = cfg.antenna_height_above_beacon_m
        d = np.sqrt((x - ax) ** 2 + (y - ay) ** 2 + dz * dz)
        loss = 10.0 * cfg.path_loss_exponent * np.log10(np.maximum(d, 0.1))
        if cfg.body_loss_db <= 0.0:
            return loss, None
        h = 0.5 * cfg.heading_window_s * 1e9
        lo, hi = np.maximum(ts - h, tf[0]), np.minimum(ts + h, tf[-1])
        span = np.maximum((hi - lo) * 1e-9, 1e-3)
        vx = (np.interp(hi, tf, xy[:, 0]) - np.interp(lo, tf, xy[:, 0])) / span
        vy = (np.interp(hi, tf, xy[:, 1]) - np.interp(lo, tf, xy[:, 1])) / span
        return loss, (vx, vy, ax - x, ay - y, np.hypot(vx, vy))

    def pocket_blocking(self, tt: np.ndarray, xy: np.ndarray, t: np.ndarray,
                        tag: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        (path loss dB, body blocking (rows, n), walking mask) of a worker's side-pocket tags.

        A worker with two tags wears one in each front pocket, each facing
        ``pocket_facing_deg`` outwards: with the antenna on his left the body shadows the
        right tag and not the left, and the other way round once he turns. Which tag is in
        which pocket is not known (nor fixed from day to day): one row per assignment (tag 0
        left, or right), tags past the second in front. Standing before any walking in the
        window, the facing is unknown too: those sightings take each of four facings to the
        antenna (towards, left side, right side, away), every combination a row.
        """
        cfg = self.cfg
        loss, (vx, vy, dx, dy, speed) = self._motion(tt, xy, t)
        walking = speed >= cfg.walking_speed_mps
        # bearing of the antenna off the walking direction, signed (left: positive); a
        # worker who stopped keeps the last walking one
        rel = np.arctan2(vx * dy - vy * dx, vx * dx + vy * dy)
        last = np.maximum.accumulate(np.where(walking, np.arange(t.size), -1))
        pre = last < 0
        rel = np.where(pre, 0.0, rel[np.maximum(last, 0)])
        turn = math.radians(cfg.pocket_facing_deg)

        def smooth(off: np.ndarray) -> np.ndarray:
            u = np.clip((np.abs(off) - math.pi / 3) / (math.pi / 3), 0.0, 1.0)
            return u * u * (3 - 2 * u)

        rows = []
        for side in (1.0, -1.0):
            facing = np.where(tag == 0, side * turn, np.where(tag == 1, -side * turn, 0.0))
            known = smooth(np.remainder(rel - facing + math.pi, 2 * math.pi) - math.pi)
            for phi in ((0.0, 0.5 * math.pi, -0.5 * math.pi, math.pi) if pre.any() else (0.0,)):
                rows.append(np.where(pre, smooth(np.remainder(
                    phi - facing + math.pi, 2 * math.pi) - math.pi), known))
        return loss, np.array(rows), walking

    def score(self, t: np.ndarray, rss: np.ndarray, tx: np.ndarray,
              track: _TrackSeries, prior: tuple[float, float] | None = None,
              base: tuple[np.ndarray, np.ndarray] | None = None,
              tag: np.ndarray | None = None) -> PairScore | None:
        """
        Fit of a beacon window to a track; None without enough co-observation.

        ``base``: (weight, "not tracked" cost) per sighting of ``t`` from the beacon's
        whole-window fit (:meth:`free_baseline`); without it the pair's own span is fitted
        (``tag``: which of the worker's tags each sighting is, for the evidence weights).
        """
        cfg = self.cfg
        tt, xy = track.arrays()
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
        tag_ok = None if tag is None else tag[inside][ok]
        pockets = (tag_ok is not None and bool(tag_ok.any()) and cfg.body_loss_db > 0.0
                   and cfg.pocket_facing_deg > 0.0)
        if pockets:
            loss, rows, walking = self.pocket_blocking(tt, xy, t_ok, tag_ok)
        else:
            loss, blocked, walking = self.channel(tt, xy, t_ok)
        level = rss[inside][ok] - tx[inside][ok]
        r0 = level + loss  # residual before body loss
        w = self._weights(t_ok, tag_ok) if base is None else base[0][inside][ok]
        # The track hypothesis: residuals around a tag bias with the learned (or default)
        # prior; the alternative "not tracked": the beacon's own level, constant, anywhere on
        # the site. A track wins by predicting the level and, above all, the trend.
        mu, learned_s = prior if prior is not None else (cfg.bias_prior_db, 0.0)
        a = min(learned_s / cfg.bias_learning_s, 1.0)
        sigma_b = cfg.bias_sigma_db + a * (cfg.learned_bias_sigma_db - cfg.bias_sigma_db)
        # Standing before any walking in the window, the worker's facing is unknown: the body
        # blocks the tag or not for that whole stretch (not half of it at every sighting, a
        # level no facing gives): the best-fitting facing of the three.
        pre = ~walking & (np.maximum.accumulate(
            np.where(walking, np.arange(walking.size), -1)) < 0)
        if pockets:
            # every pocket assignment x facing in one batched fit: the best one
            bias, c_track, mean_loss = self._robust_fit(r0 + cfg.body_loss_db * rows, w, mu,
                                                         sigma_b)
            k = int(np.argmin(c_track))
            bias, c_track, mean_loss = float(bias[k]), float(c_track[k]), float(mean_loss[k])
            blocked = rows[k]
        elif pre.any() and cfg.body_loss_db > 0.0:
            # The three facings fitted in one batched call (one row each); the first best
            # wins a tie, as a loop over them would.
            r = np.where(pre, np.array(_FACINGS)[:, None], blocked)
            bias, c_track, mean_loss = self._robust_fit(r0 + cfg.body_loss_db * r, w, mu,
                                                         sigma_b)
            k = int(np.argmin(c_track))
            bias, c_track, mean_loss = float(bias[k]), float(c_track[k]), float(mean_loss[k])
        else:
            bias, c_track, mean_loss = (float(v) for v in self._robust_fit(
                r0 + cfg.body_loss_db * blocked, w, mu, sigma_b))
        c_free = (self._free_fit(level, w, t_ok) if base is None
                  else float(base[1][inside][ok].sum()))
        cost = c_track - c_free - cfg.tagged_track_llr
        # Standing stretches carry no walking heading, so the facing chosen does not enter.
        trend = float(np.ptp(loss + cfg.body_loss_db * blocked * walking))
        return PairScore(int(r0.size), mean_loss, bias, cost, trend,
                         float(t_ok[-1] - t_ok[0]) * 1e-9)

    def _cached_score(self, key: str, tid: int, t: np.ndarray, rss: np.ndarray,
                      tx: np.ndarray, prior: tuple[float, float] | None,
                      base: tuple[np.ndarray, np.ndarray] | None = None,
                      tag: np.ndarray | None = None) -> PairScore | None:
        """
        :meth:`score`, reused while neither the window nor the prior changed.

        A pair's score only depends on the track at the sighting times, so once the track
        runs past the last sighting (plus half the heading window) it is final.
        """
        track = self._tracks[tid]
        tt, _ = track.arrays()
        if t.size == 0 or tt.size == 0:
            return None
        k = (int(t[0]), int(t[-1]), int(t.size), int(tt[0]), prior)
        hit = self._score_cache.get((key, tid))
        if hit is not None and hit[0] == k:
            return hit[1]
        sc = self.score(t, rss, tx, track, prior, base, tag)
        if tt[-1] >= t[-1] + 0.5 * self.cfg.heading_window_s * 1e9:
            self._score_cache[(key, tid)] = (k, sc)
        return sc

    def _ghost_chain(self, key: str, t: np.ndarray, rss: np.ndarray, tx: np.ndarray,
                     t_cut: int, prior: tuple[float, float] | None,
                     base: tuple[np.ndarray, np.ndarray] | None = None,
                     tag: np.ndarray | None = None) -> float:
        """
        Best explanation by ended tracks of a beacon's sightings before ``t_cut``.

        Nats against "not tracked", <= 0: non-overlapping tracks (one person's), a chain of
        segments.

        No exclusivity among beacons: an ended track may explain several beacons, so this
        only ever weakens evidence (the alternative is made as strong as the data allow).
        """
        if not self._ghosts or t.size == 0:
            return 0.0
        # the window (stamps: append-only), the cut, the prior and the ended tracks (frozen)
        mk = (key, int(t[0]), int(t[-1]), int(t.size), int(t_cut), prior, base is None,
              tuple(self._ghosts))
        c = self._chain_memo.get(mk)
        if c is None:
            c = self._chain_memo_prev.get(mk)
            if c is None:
                c = self._ghost_chain_fit(key, t, rss, tx, t_cut, prior, base, tag)
            self._chain_memo[mk] = c
        return c

    def _ghost_chain_fit(self, key: str, t: np.ndarray, rss: np.ndarray, tx: np.ndarray,
                         t_cut: int, prior: tuple[float, float] | None,
                         base: tuple[np.ndarray, np.ndarray] | None,
                         tag: np.ndarray | None = None) -> float:
        cfg = self.cfg
        segs = []
        for gid, g in self._ghosts.items():
            gt, _ = g.arrays()
            if gt[0] >= t_cut:
                continue
            sel = (t >= gt[0]) & (t <= gt[-1]) & (t < t_cut)
            if int(sel.sum()) < cfg.min_samples:
                continue
            ts = t[sel]
            # the baseline follows from the whole window: it is part of the key
            k = (int(ts[0]), int(ts[-1]), int(ts.size), prior) + (
                () if base is None else (int(t[0]), int(t[-1]), int(t.size)))
            cache = self._ghost_cache.setdefault((key, gid), {})
            if k in cache:
                sc = cache[k]
            else:
                sc = self.score(ts, rss[sel], tx[sel], g, prior,
                                None if base is None else (base[0][sel], base[1][sel]),
                                None if tag is None else tag[sel])
                if len(cache) > 16:
                    cache.clear()
                cache[k] = sc
            if sc is None or sc.mean_loss > cfg.max_cost:
                continue
            # the tagged-track prior is the current track's, not the history's
            c = sc.cost + cfg.tagged_track_llr
            if c < 0.0:
                segs.append((int(ts[0]), int(ts[-1]), c))
        if not segs:
            return 0.0
        # weighted interval scheduling: the cheapest set of segments that do not overlap
        segs.sort(key=lambda x: x[1])
        ends = [e for _, e, _ in segs]
        best = [0.0] * (len(segs) + 1)
        for n, (a, _e, c) in enumerate(segs):
            prev = int(np.searchsorted(ends, a, side='left'))  # segments ending before a
            best[n + 1] = min(best[n], best[prev] + c)
        return best[-1]

    def _cached_baseline(self, key: str, t: np.ndarray, rss: np.ndarray, tx: np.ndarray,
                         tag: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`free_baseline`, kept while the beacon's window is unchanged."""
        wk = (int(t[0]), int(t[-1]), int(t.size)) if t.size else ()
        hit = self._base_memo.get(key)
        if hit is not None and hit[0] == wk:
            return hit[1]
        base = self.free_baseline(t, rss, tx, tag)
        self._base_memo[key] = (wk, base)
        return base

    def free_baseline(self, t: np.ndarray, rss: np.ndarray, tx: np.ndarray,
                      tag: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """
        (weight, "not tracked" cost in nats) per sighting of a beacon window.

        One fit of the whole window, its prior and Occam terms shared out by weight, so that
        every pair of the beacon is scored against the same baseline.
        """
        w = self._weights(t, tag)
        if t.size == 0:
            return w, np.zeros(0)
        return w, self._fit_free(rss - tx, w, t, per_sample=True)

    def _free_fit(self, r: np.ndarray, w: np.ndarray, t: np.ndarray) -> float:
        """:meth:`_fit_free`, memoised on its exact inputs (``w`` follows from ``t``)."""
        key = t.tobytes() + r.tobytes()
        c = self._free_memo.get(key)
        if c is None:
            c = self._free_memo_prev.get(key)
            if c is None:
                c = self._fit_free(r, w, t)
            self._free_memo[key] = c
        return c

    def _fit_free(self, r: np.ndarray, w: np.ndarray, t: np.ndarray,
                  per_sample: bool = False) -> float | np.ndarray:
        """
        Cost (nats) of "not tracked": the beacon's level follows a line of its own.

        An untracked worker can be anywhere and walk anyhow, so level and slope are free
        within wide priors (the Occam factors of fitting them are what a track saves by
        predicting the level and the trend).
        """
        cfg = self.cfg
        sig2 = cfg.rssi_sigma_db ** 2
        x = (t - t.mean()) * 1e-9
        X = np.stack([np.ones_like(x), x], axis=1)
        m = np.array([cfg.no_track_level_db, 0.0])
        P = np.diag([cfg.no_track_level_sigma_db ** -2, cfg.no_track_slope_db_per_s ** -2])
        theta = np.array([float(np.median(r)), 0.0])
        for _ in range(3):
            z = np.abs(r - X @ theta) / cfg.rssi_sigma_db
            h = w * np.minimum(1.0, cfg.huber_k / np.maximum(z, 1e-9))
            A = (X.T * h) @ X / sig2 + P
            theta = np.linalg.solve(A, (X.T * h) @ r / sig2 + P @ m)
        loss = huber((r - X @ theta) / cfg.rssi_sigma_db, cfg.huber_k)
        dev = theta - m
        A = (X.T * w) @ X / sig2 + P
        occam = 0.5 * (np.linalg.slogdet(A)[1] - np.linalg.slogdet(P)[1])
        if per_sample:
            return w * loss + (0.5 * dev @ P @ dev + occam) * w / max(float(w.sum()), 1e-9)
        return float(np.sum(w * loss) + 0.5 * dev @ P @ dev + occam)

    def _robust_fit(self, r: np.ndarray, w: np.ndarray, mu: float,
                    sigma_prior: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Robust MAP offset of residuals ``r`` under N(mu, sigma_prior^2).

        ``r`` is one series (n,) or one per row (m, n: facings fitted in one call).
        Returns (offset, cost in nats: weighted Huber loss + prior + Occam factor of the
        fitted offset, mean loss per sighting), each of shape () or (m,).
        """
        cfg = self.cfg
        sig2, prec = cfg.rssi_sigma_db ** 2, 1.0 / sigma_prior ** 2
        # np.median's own arithmetic (the middle one, or the mean of the middle two) without
        # its overhead, which dominates at window sizes (~20 sightings); r is finite.
        srt, mid = np.sort(r, axis=-1), r.shape[-1] // 2
        off = (srt[..., mid:mid + 1] if r.shape[-1] % 2
               else (srt[..., mid - 1:mid] + srt[..., mid:mid + 1]) / 2.0)
        for _ in range(3):  # IRLS of the Huber loss with the Gaussian prior
            z = np.abs(r - off) / cfg.rssi_sigma_db
            h = w * np.minimum(1.0, cfg.huber_k / np.maximum(z, 1e-9))
            off = ((np.sum(h * r, axis=-1, keepdims=True) / sig2 + mu * prec)
                   / (np.sum(h, axis=-1, keepdims=True) / sig2 + prec))
        loss = huber((r - off) / cfg.rssi_sigma_db, cfg.huber_k)
        n_eff = float(w.sum())
        wl = np.sum(w * loss, axis=-1)
        off = off[..., 0]
        occam = 0.5 * math.log1p(n_eff * sigma_prior ** 2 / sig2)
        # The prior term in Python floats, row by row: float ** 2 (C pow) can differ by an
        # ulp from numpy's x * x, and these costs are kept bit-identical to a fit per facing.
        cost = np.array([float(a) + 0.5 * (float(o) - mu) ** 2 * prec + occam
                         for a, o in zip(wl.reshape(-1), off.reshape(-1), strict=True)]
                        ).reshape(wl.shape)
        return off, cost, wl / n_eff

    # --- the update -----------------------------------------------------------------------
    def update(self, tracks: Sequence[TrackObs], stamp_ns: int,
               antenna_xy: tuple[float, float] = (0.0, 0.0)) -> FusionResult:
        """Fuse at one revolution: ``tracks`` stamped ``stamp_ns``, antenna in odom."""
        cfg = self.cfg
        self.counters['updates'] += 1
        self._free_memo_prev, self._free_memo = self._free_memo, {}
        self._span_memo_prev, self._span_memo = self._span_memo, {}
        self._chain_memo_prev, self._chain_memo = self._chain_memo, {}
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
        for b, tid in list(self._held.items()):
            if tid not in self._tracks or b not in self._beacons:
                del self._held[b]
                if tid not in self._tracks:
                    self._lost[b] = stamp_ns  # the worker left the view or is occluded
                    if tid in self._ended:
                        self._lost_xy[b] = self._ended[tid]
        lost_ns = int(cfg.lost_track_s * 1e9)
        self._lost = {b: v for b, v in self._lost.items() if stamp_ns - v < lost_ns}
        self._lost_xy = {b: v for b, v in self._lost_xy.items() if b in self._lost}
        self._find_handoffs(stamp_ns)
        cand_tracks = [t.track_id for t in tracks if t.object_class in cfg.candidate_classes]
        nb, nk = len(live_beacons), len(cand_tracks)
        # Costs are nats against "not tracked" (the diagonal block on the right, 0 unless the
        # beacon's track just ended): the assignment maximises the joint likelihood.
        cost = np.full((nb, nk + nb), _BIG)
        pair_cost = np.full((nb, nk), _BIG)
        own_cost = np.full((nb, nk), _BIG)  # the pair's own fit, before memory and history
        biases = np.zeros((nb, nk))
        trends = np.zeros((nb, nk))
        spans = np.zeros((nb, nk))
        wins: list[tuple] = []
        for i, key in enumerate(live_beacons):
            t, rss, tx, tag = self._beacon_window(self._beacons[key], stamp_ns)
            lost = self._lost.get(key)
            handing_off = any(self._handoff.get((key, tid), 0.0) > 0.0 for tid in cand_tracks)
            # The worker of a lost track is most likely still there, unseen -- unless a new
            # track just appeared where it was lost: then that track is the likelier place.
            cost[i, nk + i] = 0.0 if lost is None or handing_off else (
                -cfg.lost_track_bonus_llr * (1.0 - (stamp_ns - lost) / max(lost_ns, 1)))
            prior = self._bias.get(key)
            if prior is not None:  # quantised: scores stay cached while it barely moves
                prior = (round(prior[0], 1), float(min(round(prior[1]), cfg.bias_learning_s)))
            ghost_all = None
            base = (self._cached_baseline(key, t, rss, tx, tag) if cfg.shared_free_baseline
                    else None)
            wins.append((key, t, rss, tx, prior, base, tag))
            for j, tid in enumerate(cand_tracks):
                sc = self._cached_score(key, tid, t, rss, tx, prior, base, tag)
                if sc is None:
                    continue
                c = self._remember(key, tid, sc.cost if sc.mean_loss <= cfg.max_cost
                                   else _GATED, stamp_ns)
                if sc.mean_loss > cfg.max_cost:
                    continue
                own_cost[i, j] = sc.cost
                if self._ghosts and t.size:
                    # On this track, the sightings before its birth are explained by ended
                    # tracks at best; 'not tracked' by them all along: the difference is
                    # the evidence this pair loses to the history (>= 0 up to noise).
                    if ghost_all is None:
                        ghost_all = self._ghost_chain(key, t, rss, tx, int(t[-1]) + 1, prior,
                                                      base, tag)
                    born = int(self._tracks[tid].arrays()[0][0])
                    c += self._ghost_chain(key, t, rss, tx, born, prior, base, tag) - ghost_all
                biases[i, j] = sc.bias_db
                trends[i, j] = sc.trend_db
                spans[i, j] = sc.span_s
                pair_cost[i, j] = c
                cost[i, j] = c - (cfg.hold_bonus_llr if self._held.get(key) == tid
                                        else 0.0) - self._handoff.get((key, tid), 0.0)
        if cfg.occluded_llr > 0.0 and nk:
            # 'not tracked' includes 'hidden behind a tracked person': that person's fit
            # (shared by any number of beacons) at the prior cost of the occlusion
            hidden = pair_cost.min(axis=1) + cfg.occluded_llr
            d = np.arange(nb)
            cost[d, nk + d] = np.minimum(cost[d, nk + d], hidden)
        # A track MATCHED to beacon B stays B's while B's own evidence for it holds: another
        # beacon fitting it slightly better (a lost worker's beacon, say) cannot take it.
        col = {tid: j for j, tid in enumerate(cand_tracks)}
        row = {key: i for i, key in enumerate(live_beacons)}
        for b, tid in self._held.items():
            i, j = row.get(b), col.get(tid)
            if i is not None and j is not None and pair_cost[i, j] < 0.0:
                keep = cost[i, j]
                cost[:, j] = _BIG
                cost[i, j] = keep
        fits = pair_cost < 0.0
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
                # How much less likely the best explanation without this pair is: an LLR.
                margin = float(forbidden[r2, c2].sum() - best)
                tid = cand_tracks[j]
                held = self._held.get(key) == tid
                # A hand-off continues the worker's label on the tracker's new track: no
                # label change, so no switch hold.
                handoff = (key, tid) in self._handoff
                switching = not held and not handoff and (
                    key in blocked_beacons or tid in blocked_tracks
                    or trends[i, j] < cfg.min_trend_db)
                # a late hand-off (the worker could have walked anywhere meanwhile) needs its
                # span of evidence on the new track: its prior alone passes no test
                switching = switching or (not held and handoff
                                          and (key, tid) not in self._handoff_prompt
                                          and spans[i, j] < cfg.min_match_span_s)
                if (cfg.swap_test and not held and not handoff and not switching
                        and margin >= cfg.match_llr):
                    switching = not self._separable(i, j, rows, cols, wins, own_cost,
                                                    cand_tracks)
                if margin >= (cfg.keep_llr if held else cfg.match_llr) and not switching:
                    matched[key] = tid
                    self._lost.pop(key, None)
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

    def _span_score(self, win: tuple, tid: int, lo: int, hi: int) -> PairScore | None:
        """A beacon window's fit to a track over the sightings in [lo, hi] only."""
        key, t, rss, tx, prior, base, tag = win
        sel = (t >= lo) & (t <= hi)
        if int(sel.sum()) < self.cfg.min_samples:
            return None
        ts = t[sel]
        track = self._tracks[tid]
        tt, _ = track.arrays()
        final = bool(tt[-1] >= ts[-1] + 0.5 * self.cfg.heading_window_s * 1e9)
        k = (key, tid, int(ts[0]), int(ts[-1]), int(ts.size), prior, int(t[0]), int(t[-1]),
             int(t.size), int(tt[0]), final or int(tt[-1]))
        if k in self._span_memo:
            return self._span_memo[k]
        sc = self._span_memo_prev.get(k, False)
        if sc is False:
            sc = self.score(ts, rss[sel], tx[sel], track, prior,
                            None if base is None else (base[0][sel], base[1][sel]),
                            tag[sel])
        self._span_memo[k] = sc
        return sc

    def _separable(self, i: int, j: int, rows: np.ndarray, cols: np.ndarray, wins: list,
                   own_cost: np.ndarray, cand_tracks: list[int]) -> bool:
        """
        Whether beacon ``i`` fits track ``j`` better than every other candidate track.

        Over the time both tracks existed, by match_llr, the other track's beacon (if any)
        counted the other way round. Same beacon, same sightings on both sides: no
        baseline enters.
        """
        nk = len(cand_tracks)
        on = {int(c): int(r) for r, c in zip(rows, cols, strict=True) if c < nk}
        tid = cand_tracks[j]
        tt = self._tracks[tid].arrays()[0]
        for j2, tid2 in enumerate(cand_tracks):
            if j2 == j:
                continue
            i2 = on.get(j2)
            # a swap whose pairs fit no better than 'not tracked' is no alternative
            if own_cost[i, j2] >= 0.0 or (i2 is not None and own_cost[i2, j] >= 0.0):
                continue
            tt2 = self._tracks[tid2].arrays()[0]
            lo, hi = max(int(tt[0]), int(tt2[0])), min(int(tt[-1]), int(tt2[-1]))
            if hi <= lo:
                continue  # never co-existed: the track histories do not compete
            d = 0.0
            for r, ja, jb in ((i, j2, j),) + (() if i2 is None else ((i2, j, j2),)):
                a = self._span_score(wins[r], cand_tracks[ja], lo, hi)
                b = self._span_score(wins[r], cand_tracks[jb], lo, hi)
                if a is not None and b is not None:
                    d += a.cost - b.cost
            if d < self.cfg.match_llr:
                return False
        return True

    def _remember(self, beacon: str, tid: int, cost: float, stamp_ns: int) -> float:
        """
        The pair's cost, or the faded worst of its past if that was decisively against it.

        The faded cost stays positive, and a positive cost never beats 'not tracked': a pair
        once decisively against is not matched again on that track. Forgetting it once it had
        faded below match_llr named a wrong worker (bench_fusion_sim backhoe_swing, seeds none
        11 12: precision 1.000 -> 0.926, one flip, no accuracy gained).
        """
        tau = self.cfg.contradiction_memory_s
        if tau <= 0.0:
            return cost
        key = (beacon, tid)
        prev = self._contra.get(key)
        past = -math.inf if prev is None else (
            prev[0] * math.exp(-(stamp_ns - prev[1]) * 1e-9 / tau))
        if cost > past and cost >= self.cfg.match_llr:
            self._contra[key] = (cost, stamp_ns)
            return cost
        return max(cost, past)

    def _find_handoffs(self, stamp_ns: int) -> None:
        """
        Tracks born where a matched track of a beacon ended: likely that worker re-acquired.

        The tracker holds an occluded track only briefly; when it gives the worker a new id,
        the label's history should not be thrown away. A new track counts if it was born
        (at most a second before the old one ended, an id switch) within reach of where the
        old one ended; its prior decays with the gap. Only a prompt one (born within
        ``handoff_prompt_s``) continues the label at once: after a long gap the reach covers
        half the site (see ``min_match_span_s``).
        """
        cfg = self.cfg
        if cfg.handoff_llr <= 0.0:
            return
        lost_ns = max(int(cfg.lost_track_s * 1e9), 1)
        for b, (lx, ly) in self._lost_xy.items():
            t_lost = self._lost[b]
            for tid, (t_born, x, y) in self._born.items():
                if (b, tid) in self._handoff_seen or t_born < t_lost - 1_000_000_000:
                    continue
                self._handoff_seen.add((b, tid))
                gap_s = max(t_born - t_lost, 0) * 1e-9 + cfg.handoff_coast_s
                reach = cfg.handoff_radius_m + cfg.handoff_speed_mps * gap_s
                if math.hypot(x - lx, y - ly) <= reach:
                    # born before the loss (an id switch): the full prior, never more
                    self._handoff[(b, tid)] = cfg.handoff_llr * min(1.0, max(
                        0.0, 1.0 - (t_born - t_lost) / lost_ns))
                    if t_born - t_lost <= cfg.handoff_prompt_s * 1e9:
                        self._handoff_prompt.add((b, tid))
        live = set(self._born)
        self._handoff_seen = {k for k in self._handoff_seen if k[1] in live}

    def _learn_bias(self, beacon: str, bias_db: float, stamp_ns: int) -> None:
        dt = 0.0 if self._last_update_ns is None else max(
            0.0, min((stamp_ns - self._last_update_ns) * 1e-9, 1.0))
        mu, seconds = self._bias.get(beacon, (bias_db, 0.0))
        a = min(dt / max(seconds + dt, 1e-9), dt / self.cfg.bias_learning_s) if dt else 0.0
        self._bias[beacon] = (mu + a * (bias_db - mu), min(seconds + dt, 1e6))

    def matches(self) -> dict[str, int]:
        """Current beacon -> track matches."""
        return dict(self._held)


