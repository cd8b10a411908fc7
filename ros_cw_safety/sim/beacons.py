"""
BLE iBeacon advertisements of the tagged workers (pure: positions in, advertisements out).

Channel model per advertisement, beacon in the worker's front pocket, receiver antenna on the
machine's upper structure::

    RSSI = TxPower - 10 n log10(d) + N(0, shadowing_db) - body_loss_db * blocked

``TxPower`` is the beacon's calibrated RSSI at 1 m (registry ``tx_power_dbm``, else the
scenario's default, the paper's -63 dBm); ``blocked`` ramps 0 -> 1 as the antenna moves from
the worker's side (60°) to behind the worker (120°+), i.e. when the body is between the two.
Each beacon advertises every ``interval_s`` with a 0–10 ms random advDelay (BLE spec) and is
heard with probability 1 - ``loss_probability``; below -100 dBm nothing is heard.

Advertisements are the agreed UDP JSON datagrams of the fake BlueZ service::

    {"stamp_ns": int, "address": "C0:FF:EE:00:00:01", "rssi": int, "tx_power": int,
     "manufacturer_data": {"76": "0215<uuid 16 bytes><major BE><minor BE><power i8>"}}
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ros_cw_safety.ble.ibeacon import encode_ibeacon
from ros_cw_safety.ble.registry import WorkerRegistry
from ros_cw_safety.contract import beacon_key
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.sim.scenario import BeaconSpec
from ros_cw_safety.sim.yamlnodes import ScenarioError

APPLE_COMPANY_ID = 0x004C
SENSITIVITY_DBM = -100.0


@dataclass(frozen=True)
class Tag:
    """One registered beacon."""

    worker_id: str
    uuid: str
    major: int
    minor: int
    tx_power_dbm: float | None
    address: str

    @property
    def beacon(self) -> str:
        """'<uuid>/<major>/<minor>' as the contract spells it."""
        return beacon_key(self.uuid, self.major, self.minor)

    def payload_hex(self, measured_power: int) -> str:
        """Apple manufacturer data: 02 15, UUID, major BE, minor BE, signed measured power."""
        return encode_ibeacon(self.uuid, self.major, self.minor, int(measured_power)).hex()


def load_tags(path: str | Path) -> dict[str, Tag]:
    """worker_id -> Tag from the worker registry YAML (config/workers.yaml, ble.registry)."""
    try:
        registry = WorkerRegistry.load(path)
    except ConfigError as err:
        raise ScenarioError(str(err)) from err
    # Simulated tags get stable addresses in registry order.
    return {w.worker_id: Tag(w.worker_id, w.uuid, w.major, w.minor, w.tx_power_dbm,
                             f'C0:FF:EE:00:00:{i + 1:02X}')
            for i, w in enumerate(registry)}


def rssi_model(distance_m: np.ndarray, tx_power_dbm: float, spec: BeaconSpec,
               blocked: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """RSSI (float dBm) for distances (m) and body-blocking factors 0..1."""
    d = np.maximum(np.asarray(distance_m, float), 0.1)
    mean = tx_power_dbm - 10.0 * spec.path_loss_exponent * np.log10(d)
    return mean + rng.normal(0.0, spec.shadowing_db, d.shape) - spec.body_loss_db * blocked


def blocking(heading: float, beacon_xy: np.ndarray, receiver_xy: np.ndarray) -> float:
    """0 when the receiver is in front of the worker, 1 when the body is in between."""
    to_rx = math.atan2(receiver_xy[1] - beacon_xy[1], receiver_xy[0] - beacon_xy[0])
    off = abs(math.remainder(to_rx - heading, 2 * math.pi))
    x = min(max((off - math.radians(60)) / math.radians(60), 0.0), 1.0)
    return x * x * (3 - 2 * x)


def advert_times(index: int, t0: float, t1: float, spec: BeaconSpec, seed: int) -> np.ndarray:
    """Advertising instants of beacon ``index`` in [t0, t1), heard (after losses)."""
    phase = (index * 0.137 + 0.05) % spec.interval_s
    k0 = max(0, math.floor((t0 - phase) / spec.interval_s) - 1)
    k1 = math.ceil((t1 - phase) / spec.interval_s) + 1
    ks = np.arange(k0, k1)
    out = []
    for k in ks:
        r = np.random.default_rng([seed, 7919, index, int(k)])
        t = phase + k * spec.interval_s + r.uniform(0.0, 0.010)
        if t0 <= t < t1 and r.random() >= spec.loss_probability:
            out.append(t)
    return np.array(out)
