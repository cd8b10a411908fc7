"""
The worker registry: which iBeacon each worker carries (config/workers.yaml).

.. code-block:: yaml

    workers:
      - worker_id: w1            # unique, used on every topic
        name: Tanaka             # shown to the operator
        role: banksman           # optional
        beacon: {uuid: 6f1c2a10-..., major: 100, minor: 1, tx_power_dbm: -61.0}

``tx_power_dbm`` (optional) is the beacon's calibrated RSSI at 1 m; without it the ranging
uses the beacon's own measured power or the configured default (the paper's -63 dBm).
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
class Worker:
    """One registered worker and the beacon they carry."""

    worker_id: str
    name: str
    role: str
    uuid: str
    major: int
    minor: int
    tx_power_dbm: float | None = None

    @property
    def beacon(self) -> str:
        """The contract's beacon id '<uuid>/<major>/<minor>'."""
        return beacon_key(self.uuid, self.major, self.minor)


_WORKER_KEYS = {'worker_id', 'name', 'role', 'beacon'}
_BEACON_KEYS = {'uuid', 'major', 'minor', 'tx_power_dbm'}


def _u16(where: str, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 0xFFFF:
        raise ConfigError(f'{where}.beacon.{key}: expected an integer 0..65535, got {value!r}')
    return value


def _worker(where: str, item: Any) -> Worker:
    if not isinstance(item, dict):
        raise ConfigError(f'{where}: expected a mapping')
    unknown = sorted(set(item) - _WORKER_KEYS)
    if unknown:
        raise ConfigError(f'{where}.{unknown[0]}: unknown key')
    for key in ('worker_id', 'name'):
        if not isinstance(item.get(key), str) or not item[key]:
            raise ConfigError(f'{where}.{key}: expected a non-empty string')
    role = item.get('role', '')
    if not isinstance(role, str):
        raise ConfigError(f'{where}.role: expected a string')
    b = item.get('beacon')
    if not isinstance(b, dict):
        raise ConfigError(f'{where}.beacon: expected a mapping with uuid, major, minor')
    unknown = sorted(set(b) - _BEACON_KEYS)
    if unknown:
        raise ConfigError(f'{where}.beacon.{unknown[0]}: unknown key')
    try:
        uid = str(uuid_mod.UUID(str(b.get('uuid'))))
    except ValueError as err:
        raise ConfigError(f'{where}.beacon.uuid: not a UUID: {b.get("uuid")!r}') from err
    tx = b.get('tx_power_dbm')
    if tx is not None:
        if isinstance(tx, bool) or not isinstance(tx, (int, float)) or not -120 <= tx <= 20:
            raise ConfigError(f'{where}.beacon.tx_power_dbm: expected -120..20 dBm, got {tx!r}')
        tx = float(tx)
    return Worker(item['worker_id'], item['name'], role, uid,
                  _u16(where, 'major', b.get('major')), _u16(where, 'minor', b.get('minor')), tx)


class WorkerRegistry:
    """Beacon id -> worker lookup."""

    def __init__(self, workers: Iterable[Worker] = ()) -> None:
        self._by_beacon: dict[str, Worker] = {}
        self._by_id: dict[str, Worker] = {}
        for w in workers:
            if w.beacon in self._by_beacon:
                raise ConfigError(f'workers: beacon {w.beacon} is registered twice')
            if w.worker_id in self._by_id:
                raise ConfigError(f'workers: worker_id {w.worker_id!r} is registered twice')
            self._by_beacon[w.beacon] = w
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

    def by_worker_id(self, worker_id: str) -> Worker | None:
        """The worker with this id, or None."""
        return self._by_id.get(worker_id)

    def __iter__(self):  # noqa: ANN204 - iterator of Worker
        return iter(self._by_beacon.values())

    def __len__(self) -> int:
        return len(self._by_beacon)
