"""
BLE iBeacon advertisements of the tagged workers (pure: positions in, advertisements out).

Channel model per advertisement, beacon in the worker's front pocket, receiver antenna on the
machine's upper structure::

    RSSI = TxPower - 10 n log10(d) + N(0, shadowing_db) - body_loss_db * blocked

``TxPower`` is the beacon's calibrated RSSI at 1 m (registry ``tx_power_dbm``, else the
scenario's default, the paper's -63 dBm); ``blocked`` ramps 0 -> 1 as the antenna moves from
60° to 120°+ off the way the tag faces, i.e. when the body is between the two.
Each beacon advertises every ``interval_s`` with a 0–10 ms random advDelay (BLE spec) and is
heard with probability 1 - ``loss_probability``; below -100 dBm nothing is heard.

A worker may carry several tags (the registry lists them; the companion paper's workers had two,
one in each front pocket). A single tag sits in the middle of the front, facing the way the
worker faces. Two or more: the first in the left front pocket, the second in the right
(``POCKET_SIDE_M`` off the middle, facing ``POCKET_FACING_DEG`` outwards: with the antenna at
the worker's left the body shadows the right tag, not the left), any further ones in front.
Every tag advertises on its own (own phase, advDelay, losses and fading).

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
POCKET_SIDE_M = 0.12  # a front trouser pocket, off the body's middle
POCKET_FRONT_M = 0.08
POCKET_FACING_DEG = 45.0  # outwards of the heading: the pocket is on the front of the thigh
POCKETS = ('front', 'left', 'right')


@dataclass(frozen=True)
class Tag:
    """One registered beacon, worn in ``pocket`` (front, left or right)."""

    worker_id: str
    uuid: str
    major: int
    minor: int
    tx_power_dbm: float | None
    address: str
    pocket: str = 'front'
    index: int = 0  # its place in the worker's list of beacons

    @property
    def beacon(self) -> str:
        """'<uuid>/<major>/<minor>' as the contract spells it."""
        return beacon_key(self.uuid, self.major, self.minor)

    def payload_hex(self, measured_power: int) -> str:
        """Apple manufacturer data: 02 15, UUID, major BE, minor BE, signed measured power."""
        return encode_ibeacon(self.uuid, self.major, self.minor, int(measured_power)).hex()


def load_worker_tags(path: str | Path) -> dict[str, tuple[Tag, ...]]:
    """worker_id -> his tags, from the worker registry YAML (config/workers.yaml)."""
    try:
        registry = WorkerRegistry.load(path)
    except ConfigError as err:
        raise ScenarioError(str(err)) from err
    out = {}
    # Stable addresses in registry order: the k-th tag of the i-th worker is
    # C0:FF:EE:00:<k>:<i + 1> (a worker's first tag keeps the one-tag address).
    for i, w in enumerate(registry):
        n = len(w.beacons)
        out[w.worker_id] = tuple(
            Tag(w.worker_id, b.uuid, b.major, b.minor, b.tx_power_dbm,
                f'C0:FF:EE:00:{k:02X}:{i + 1:02X}',
                'front' if n == 1 or k >= 2 else ('left', 'right')[k], k)
            for k, b in enumerate(w.beacons))
    return out


def load_tags(path: str | Path) -> dict[str, Tag]:
    """worker_id -> his first (primary) tag, from the worker registry YAML."""
    return {w: tags[0] for w, tags in load_worker_tags(path).items()}


def pocket_xy(xy: np.ndarray, heading: float, pocket: str) -> np.ndarray:
    """Ground position of a tag in ``pocket`` of a worker at ``xy`` facing ``heading``."""
    if pocket == 'front':
        return np.asarray(xy, float)[:2]
    side = POCKET_SIDE_M if pocket == 'left' else -POCKET_SIDE_M
    c, s = math.cos(heading), math.sin(heading)
    return np.array([xy[0] + POCKET_FRONT_M * c - side * s,
                     xy[1] + POCKET_FRONT_M * s + side * c])


def tag_facing(heading: float, pocket: str) -> float:
    """The way a tag in ``pocket`` faces (rad): the heading, turned outwards for a side pocket."""
    if pocket == 'front':
        return heading
    turn = math.radians(POCKET_FACING_DEG)
    return heading + (turn if pocket == 'left' else -turn)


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


def advert_times(index: int, t0: float, t1: float, spec: BeaconSpec, seed: int,
                 tag: int = 0) -> np.ndarray:
    """
    Advertising instants of worker ``index``'s ``tag``-th beacon in [t0, t1), heard.

    Every tag has its own phase (from the seed, past the first: a worker's tags are switched
    on at different moments), advDelay and losses.
    """
    phase = ((index * 0.137 + 0.05) % spec.interval_s if tag == 0 else
             float(np.random.default_rng([seed, 7907, index, tag]).uniform(0.0, spec.interval_s)))
    k0 = max(0, math.floor((t0 - phase) / spec.interval_s) - 1)
    k1 = math.ceil((t1 - phase) / spec.interval_s) + 1
    ks = np.arange(k0, k1)
    out = []
    extra = [tag] if tag else []  # the first tag's draws as with one tag per worker
    for k in ks:
        r = np.random.default_rng([seed, 7919, index, int(k)] + extra)
        t = phase + k * spec.interval_s + r.uniform(0.0, 0.010)
        if t0 <= t < t1 and r.random() >= spec.loss_probability:
            out.append(t)
    return np.array(out)
