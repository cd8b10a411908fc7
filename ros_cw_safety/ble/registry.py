"""
The worker registry: which iBeacon(s) each worker carries (config/workers.yaml).

.. code-block:: yaml

    workers:
      - worker_id: w1            # unique, used on every topic
        name: Tanaka             # shown to the operator
        role: banksman           # optional
        beacon: {uuid: 6f1c2a10-..., major: 100, minor: 1, tx_power_dbm: -61.0}
      - worker_id: w2            # several tags (the paper: two, one in each front pocket)
        name: Suzuki
        beacons:
          - {uuid: 6f1c2a10-..., major: 100, minor: 2}
          - {uuid: 6f1c2a10-..., major: 101, minor: 2, tx_power_dbm: -65.0}

A worker gives ``beacon`` (one) or ``beacons`` (a list, one or more), not both. The first
beacon is the worker's *primary* one: the id the fusion reports the worker under. A beacon
belongs to one worker only. ``tx_power_dbm`` (optional, per beacon) is the beacon's calibrated
RSSI at 1 m; without it the ranging uses the beacon's own measured power or the configured
default (the paper's -63 dBm).
"""

from __future__ import annotations

import uuid as uuid_mod
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import yaml
from ros_cw_safety.contract import beacon_key
from ros_cw_safety.errors import ConfigError


@dataclass(frozen=True)
class Beacon:
    """One registered iBeacon (uuid/major/minor) and its optional calibration."""

    uuid: str
    major: int
    minor: int
    tx_power_dbm: float | None = None

    @property
    def key(self) -> str:
        """The contract's beacon id '<uuid>/<major>/<minor>'."""
        return beacon_key(self.uuid, self.major, self.minor)


@dataclass(frozen=True)
class Worker:
    """
    One registered worker and the beacon(s) they carry.

    ``uuid``/``major``/``minor``/``tx_power_dbm`` are the primary (first) beacon's;
    ``more_beacons`` the others, in registry order.
    """

    worker_id: str
    name: str
    role: str
    uuid: str
    major: int
    minor: int
    tx_power_dbm: float | None = None
    more_beacons: tuple[Beacon, ...] = ()

    @property
    def beacon(self) -> str:
        """The primary beacon's contract id '<uuid>/<major>/<minor>'."""
        return beacon_key(self.uuid, self.major, self.minor)

    @property
    def beacons(self) -> tuple[Beacon, ...]:
        """Every beacon of the worker, the primary one first."""
        return (Beacon(self.uuid, self.major, self.minor, self.tx_power_dbm),
                *self.more_beacons)


_WORKER_KEYS = {'worker_id', 'name', 'role', 'beacon', 'beacons'}
_BEACON_KEYS = {'uuid', 'major', 'minor', 'tx_power_dbm'}


def _u16(where: str, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 0xFFFF:
        raise ConfigError(f'{where}.{key}: expected an integer 0..65535, got {value!r}')
    return value


def _mapping(where: str, item: Any, keys: set[str], expected: str) -> None:
    if not isinstance(item, dict):
        raise ConfigError(f'{where}: expected {expected}')
    unknown = sorted(set(item) - keys)
    if unknown:
        raise ConfigError(f'{where}.{unknown[0]}: unknown key')


def _beacon(where: str, b: Any) -> Beacon:
    _mapping(where, b, _BEACON_KEYS, 'a mapping with uuid, major, minor')
    try:
        uid = str(uuid_mod.UUID(str(b.get('uuid'))))
    except ValueError as err:
        raise ConfigError(f'{where}.uuid: not a UUID: {b.get("uuid")!r}') from err
    tx = b.get('tx_power_dbm')
    if tx is not None:
        if isinstance(tx, bool) or not isinstance(tx, (int, float)) or not -120 <= tx <= 20:
            raise ConfigError(f'{where}.tx_power_dbm: expected -120..20 dBm, got {tx!r}')
        tx = float(tx)
    return Beacon(uid, _u16(where, 'major', b.get('major')), _u16(where, 'minor', b.get('minor')),
                  tx)


def _worker(where: str, item: Any) -> Worker:
    _mapping(where, item, _WORKER_KEYS, 'a mapping')
    for key in ('worker_id', 'name'):
        if not isinstance(item.get(key), str) or not item[key]:
            raise ConfigError(f'{where}.{key}: expected a non-empty string')
    role = item.get('role', '')
    if not isinstance(role, str):
        raise ConfigError(f'{where}.role: expected a string')
    if ('beacon' in item) == ('beacons' in item):
        raise ConfigError(f'{where}: expected "beacon" (one) or "beacons" (a list), '
                          'not both or neither')
    if 'beacon' in item:
        beacons = [_beacon(f'{where}.beacon', item['beacon'])]
    else:
        items = item['beacons']
        if not isinstance(items, list) or not items:
            raise ConfigError(f'{where}.beacons: expected a non-empty list of beacons')
        beacons = [_beacon(f'{where}.beacons[{i}]', b) for i, b in enumerate(items)]
    first = beacons[0]
    return Worker(item['worker_id'], item['name'], role, first.uuid, first.major, first.minor,
                  first.tx_power_dbm, tuple(beacons[1:]))


class WorkerRegistry:
    """Beacon id -> worker lookup (a worker may carry several beacons)."""

    def __init__(self, workers: Iterable[Worker] = ()) -> None:
        self._by_beacon: dict[str, Worker] = {}
        self._beacon: dict[str, Beacon] = {}
        self._by_id: dict[str, Worker] = {}
        for w in workers:
            if w.worker_id in self._by_id:
                raise ConfigError(f'workers: worker_id {w.worker_id!r} is registered twice')
            for b in w.beacons:
                other = self._by_beacon.get(b.key)
                if other is not None:
                    # one tag, two people: its sightings would name either of them
                    whom = (f'worker {w.worker_id!r}' if other is w else
                            f'workers {other.worker_id!r} and {w.worker_id!r}')
                    raise ConfigError(f'workers: beacon {b.key} is registered twice ({whom})')
                self._by_beacon[b.key] = w
                self._beacon[b.key] = b
            self._by_id[w.worker_id] = w

    @classmethod
    def from_mapping(cls, data: Any, source: str = 'workers') -> WorkerRegistry:
        """Validate a loaded registry mapping ``{'workers': [...]}``."""
        if not isinstance(data, dict) or not isinstance(data.get('workers', []), list):
            raise ConfigError(f'{source}: expected a mapping with a "workers" list')
        return cls(_worker(f'{source}: workers[{i}]', item)
                   for i, item in enumerate(data.get('workers') or []))

    @classmethod
    def load(cls, path: str | Path) -> WorkerRegistry:
        """Read and validate a registry YAML file."""
        p = Path(path)
        try:
            data = yaml.safe_load(p.read_text())
        except OSError as err:
            raise ConfigError(f'worker registry {p}: cannot read ({err.strerror})') from err
        except yaml.YAMLError as err:
            raise ConfigError(f'worker registry {p}: invalid YAML ({err})') from err
        return cls.from_mapping(data, source=str(p))

    def lookup(self, beacon: str) -> Worker | None:
        """The worker carrying ``beacon`` ('<uuid>/<major>/<minor>'), or None."""
        return self._by_beacon.get(beacon)

    def beacon(self, beacon: str) -> Beacon | None:
        """The registered beacon ``beacon`` (its calibration), or None."""
        return self._beacon.get(beacon)

    def by_worker_id(self, worker_id: str) -> Worker | None:
        """The worker with this id, or None."""
        return self._by_id.get(worker_id)

    def __iter__(self):  # noqa: ANN204 - iterator of Worker
        return iter(self._by_id.values())

    def __len__(self) -> int:
        """Number of workers (not beacons)."""
        return len(self._by_id)
