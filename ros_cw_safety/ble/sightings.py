"""
From received advertisements to sightings (pure: time enters as ``stamp_ns``).

Parses, looks the beacon up in the registry, smooths and ranges it, and keeps the counters
and per-beacon rate / age the scanner node reports on /diagnostics.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, Mapping

from ros_cw_safety.ble.ibeacon import AdvertKind, parse_manufacturer_data
from ros_cw_safety.ble.ranging import BeaconRanger, RangingConfig
from ros_cw_safety.ble.registry import WorkerRegistry


@dataclass(frozen=True)
class Sighting:
    """One iBeacon advertisement, ranged (the contract's SIGHTING_KEYS)."""

    uuid: str
    major: int
    minor: int
    address: str
    rssi_dbm: int
    smoothed_rssi_dbm: float
    tx_power_dbm: float
    distance_m: float
    worker_id: str
    known: bool
    stamp_ns: int

    @property
    def beacon(self) -> str:
        """'<uuid>/<major>/<minor>'."""
        return f'{self.uuid}/{self.major}/{self.minor}'

    def values(self) -> dict[str, Any]:
        """KeyValues in SIGHTING_KEYS order."""
        return {'uuid': self.uuid, 'major': self.major, 'minor': self.minor,
                'address': self.address, 'rssi_dbm': self.rssi_dbm,
                'smoothed_rssi_dbm': self.smoothed_rssi_dbm,
                'tx_power_dbm': self.tx_power_dbm, 'distance_m': self.distance_m,
                'worker_id': self.worker_id, 'known': self.known, 'stamp_ns': self.stamp_ns}


@dataclass(frozen=True)
class BeaconStats:
    """Per-beacon health: sighting rate over the rate window and age of the last one."""

    beacon: str
    worker_id: str
    known: bool
    count: int
    rate_hz: float
    last_age_s: float
    distance_m: float


class SightingProcessor:
    """Advertisement -> Sighting, with counters."""

    def __init__(self, registry: WorkerRegistry, ranging: RangingConfig, *,
                 report_unknown: bool = True, rate_window_s: float = 10.0,
                 forget_after_s: float = 300.0) -> None:
        self.registry = registry
        self.ranger = BeaconRanger(ranging)
        self.report_unknown = report_unknown
        self.rate_window_ns = int(rate_window_s * 1e9)
        self.forget_after_ns = int(forget_after_s * 1e9)
        self.counters = {'ibeacon': 0, 'other': 0, 'malformed': 0, 'unknown_beacon': 0,
                         'invalid_rssi': 0}
        self._stamps: dict[str, deque[int]] = {}
        self._last: dict[str, Sighting] = {}
        self._count: dict[str, int] = {}
        self._first: dict[str, int] = {}

    def process(self, stamp_ns: int, address: str, rssi_dbm: int,
                manufacturer_data: Mapping[int, bytes]) -> Sighting | None:
        """One advertisement; returns its sighting, or None (counted) when not one of ours."""
        res = parse_manufacturer_data(manufacturer_data)
        if res.kind is AdvertKind.OTHER:
            self.counters['other'] += 1
            return None
        if res.kind is AdvertKind.MALFORMED:
            self.counters['malformed'] += 1
            return None
        # BlueZ reports 127 / -127 for "RSSI not available"; 0 dBm is not a received level.
        if not -126 <= rssi_dbm <= -1:
            self.counters['invalid_rssi'] += 1
            return None
        self.counters['ibeacon'] += 1
        b = res.beacon
        assert b is not None
        worker = self.registry.lookup(b.key)
        if worker is None:
            self.counters['unknown_beacon'] += 1
            if not self.report_unknown:
                return None
        # the calibration is the beacon's own (a worker's tags may differ)
        reg = self.registry.beacon(b.key)
        tx = self.ranger.tx_power(reg.tx_power_dbm if reg else None, b.measured_power_dbm)
        rng = self.ranger.add(b.key, stamp_ns, rssi_dbm, tx)
        s = Sighting(b.uuid, b.major, b.minor, address, int(rssi_dbm), rng.smoothed_rssi_dbm,
                     rng.tx_power_dbm, rng.distance_m, worker.worker_id if worker else '',
                     worker is not None, stamp_ns)
        dq = self._stamps.setdefault(b.key, deque())
        dq.append(stamp_ns)
        self._last[b.key] = s
        self._count[b.key] = self._count.get(b.key, 0) + 1
        self._first.setdefault(b.key, stamp_ns)
        return s

    def stats(self, now_ns: int) -> list[BeaconStats]:
        """Per-beacon rate and last-sighting age at ``now_ns`` (forgets long-gone beacons)."""
        out = []
        for key in list(self._stamps):
            dq = self._stamps[key]
            last = self._last[key]
            if now_ns - last.stamp_ns > self.forget_after_ns:
                del self._stamps[key], self._last[key], self._count[key], self._first[key]
                continue
            while dq and dq[0] < now_ns - self.rate_window_ns:
                dq.popleft()
            # Over the window, or over the time since first heard while that is shorter.
            span_s = max(min(self.rate_window_ns, now_ns - self._first[key]) * 1e-9, 1.0)
            out.append(BeaconStats(key, last.worker_id, last.known, self._count[key],
                                   len(dq) / span_s,
                                   max(0.0, (now_ns - last.stamp_ns) * 1e-9), last.distance_m))
        return out
