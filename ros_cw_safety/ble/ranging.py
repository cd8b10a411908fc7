"""
RSSI ranging and per-beacon smoothing (pure; time enters as ``stamp_ns``).

Distance from the log-distance path-loss model of the companion paper::

    D = 10 ** ((TxPower - RSS) / (10 n))      (n = 2: free space, the paper's equation)

with TxPower the RSSI at 1 m (-63 dBm in the paper). RSSI samples arrive sparse and irregular
(the kernel de-duplicates advertisements, BlueZ scans in windows, bodies shadow the tag), so
the smoother is a *time-constant* exponential filter in dB: a sample after a gap ``dt`` gets
weight ``1 - exp(-dt / tau)``, whatever the sampling rate; after a gap longer than
``reset_after_s`` the old estimate is dropped instead of dragged along; a sample further than
``spike_db`` from the estimate only moves it by ``spike_db`` (one body-shadowed or multipath
advertisement does not make a worker jump), and consecutive out-of-band samples are followed,
so a genuine step is tracked after a couple of samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from ros_cw_safety.config import meta, validate

DEFAULT_TX_POWER_DBM = -63.0
DEFAULT_PATH_LOSS_EXPONENT = 2.0


def rssi_to_distance(rssi_dbm, tx_power_dbm=DEFAULT_TX_POWER_DBM,  # noqa: ANN001, ANN201
                     path_loss_exponent: float = DEFAULT_PATH_LOSS_EXPONENT):
    """D = 10^((TxPower - RSS) / (10 n)) in metres; scalars or numpy arrays (dBm)."""
    out = np.power(10.0, (np.asarray(tx_power_dbm, dtype=float)
                          - np.asarray(rssi_dbm, dtype=float)) / (10.0 * path_loss_exponent))
    return float(out) if out.ndim == 0 else out


def distance_to_rssi(distance_m, tx_power_dbm=DEFAULT_TX_POWER_DBM,  # noqa: ANN001, ANN201
                     path_loss_exponent: float = DEFAULT_PATH_LOSS_EXPONENT):
    """The model's inverse: RSS = TxPower - 10 n log10(D) (dBm)."""
    out = np.asarray(tx_power_dbm, dtype=float) - 10.0 * path_loss_exponent * np.log10(
        np.maximum(np.asarray(distance_m, dtype=float), 1e-3))
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class RangingConfig:
    """Ranging model and smoothing."""

    default_tx_power_dbm: float = field(default=DEFAULT_TX_POWER_DBM, metadata=meta(
        'RSSI at 1 m used when neither the registry nor the beacon gives one.',
        min=-120.0, max=20.0))
    use_measured_power: bool = field(default=False, metadata=meta(
        'Use the measured power the beacon advertises when the registry has no calibration '
        '(otherwise default_tx_power_dbm, as in the paper).'))
    path_loss_exponent: float = field(default=DEFAULT_PATH_LOSS_EXPONENT, metadata=meta(
        'Path-loss exponent n of D = 10^((TxPower - RSS)/(10 n)).', min=1.0, max=6.0))
    smoothing_tau_s: float = field(default=2.0, metadata=meta(
        'Time constant of the per-beacon RSSI filter.', min=0.0, max=60.0))
    reset_after_s: float = field(default=10.0, metadata=meta(
        'A gap longer than this restarts the filter from the next sample.', min=0.1))
    spike_db: float = field(default=12.0, metadata=meta(
        'Innovations beyond this many dB are clipped (twice in a row: followed).', min=1.0))

    def __post_init__(self) -> None:
        validate(self)


class RssiSmoother:
    """Time-constant exponential RSSI filter of one beacon, robust to spikes and gaps."""

    __slots__ = ('_cfg', '_last_ns', '_value', '_outliers')

    def __init__(self, cfg: RangingConfig) -> None:
        self._cfg = cfg
        self._last_ns: int | None = None
        self._value = math.nan
        self._outliers = 0

    @property
    def value(self) -> float:
        """The smoothed RSSI (dBm), NaN before the first sample."""
        return self._value

    def update(self, stamp_ns: int, rssi_dbm: float) -> float:
        """Add one sample; returns the smoothed RSSI (dBm)."""
        cfg = self._cfg
        if self._last_ns is None or (stamp_ns - self._last_ns) * 1e-9 > cfg.reset_after_s:
            self._value, self._last_ns, self._outliers = float(rssi_dbm), stamp_ns, 0
            return self._value
        dt = max(0.0, (stamp_ns - self._last_ns) * 1e-9)
        self._last_ns = max(self._last_ns, stamp_ns)
        innovation = float(rssi_dbm) - self._value
        if abs(innovation) > cfg.spike_db:
            self._outliers += 1
            if self._outliers < 2:
                innovation = math.copysign(cfg.spike_db, innovation)
        else:
            self._outliers = 0
        # dt == 0 (two sightings in one receive instant) still averages, with a floor weight.
        alpha = 1.0 if cfg.smoothing_tau_s == 0.0 else max(
            1.0 - math.exp(-dt / cfg.smoothing_tau_s), 0.1)
        self._value += alpha * innovation
        return self._value


@dataclass(frozen=True)
class Range:
    """Ranging result of one sighting."""

    smoothed_rssi_dbm: float
    tx_power_dbm: float
    distance_m: float


class BeaconRanger:
    """Per-beacon smoothing + the distance model."""

    def __init__(self, cfg: RangingConfig) -> None:
        self.cfg = cfg
        self._smoothers: dict[str, RssiSmoother] = {}

    def tx_power(self, calibrated_dbm: float | None, measured_dbm: int | None) -> float:
        """TxPower: registry calibration, else measured power (if enabled), else the default."""
        if calibrated_dbm is not None:
            return float(calibrated_dbm)
        if self.cfg.use_measured_power and measured_dbm is not None and measured_dbm < 0:
            return float(measured_dbm)
        return self.cfg.default_tx_power_dbm

    def add(self, beacon: str, stamp_ns: int, rssi_dbm: float, tx_power_dbm: float) -> Range:
        """Smooth one sample of ``beacon`` and range it."""
        sm = self._smoothers.get(beacon)
        if sm is None:
            sm = self._smoothers[beacon] = RssiSmoother(self.cfg)
        smoothed = sm.update(stamp_ns, rssi_dbm)
        d = rssi_to_distance(smoothed, tx_power_dbm, self.cfg.path_loss_exponent)
        return Range(smoothed, tx_power_dbm, d)
