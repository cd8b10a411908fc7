"""
Simulated revolutions for the odometry and tracker benches, cached on disk (simulating costs
~40-110 ms per revolution; the benches run many configurations over the same revolutions).

    revs = load_revolutions('backhoe_swing', seed=0, n=600)   # list[SimRevolution]

The cache key is the scenario file's content, the seed and the revolution index, so editing a
scenario invalidates it. Cache directory: $CW_SIM_CACHE or /tmp/cw_sim_cache.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ros_cw_safety import sim as sim_package
from ros_cw_safety.sim import Simulator, load_scenario
from ros_cw_safety.sim.scenario import SCENARIO_DIR

BENCH_SCENARIOS = Path(__file__).resolve().parent / 'scenarios'


@dataclass
class SimRevolution:
    """What the benches need of one simulated revolution."""

    index: int
    stamp_ns: int
    points: np.ndarray  # POINT_DTYPE, sensor frame, time relative to stamp_ns
    point_class: np.ndarray  # (N,) truth object class per point ('' ground/pit/walls)
    truth: dict  # the revolution's truth record (site frame)


def scenario_path(name: str) -> Path:
    """A shipped scenario name, a bench scenario name (bench/scenarios) or a .yaml path."""
    for p in (Path(name), SCENARIO_DIR / f'{name}.yaml', BENCH_SCENARIOS / f'{name}.yaml'):
        if p.is_file():
            return p
    raise FileNotFoundError(f'no scenario {name!r}')


def cache_key(name: str, seed: int = 0, t0_ns: int = 1_700_000_000_000_000_000) -> str:
    """Key of a scenario's cached revolutions: its file, the simulator's code, seed and t0."""
    path = scenario_path(name)
    h = hashlib.sha1(path.read_bytes() + json.dumps([seed, t0_ns]).encode())
    for f in sorted((Path(sim_package.__file__).parent).glob('*.py')):
        h.update(f.read_bytes())  # a changed simulator must not serve old revolutions
    return f'{path.stem}_{h.hexdigest()[:12]}'


def config_overrides(config_class: type, items: list[str]) -> dict:
    """``key=value`` overrides of a config dataclass, typed by each field's default."""
    fields = {f.name: f for f in dataclasses.fields(config_class)}
    out = {}
    for item in items:
        k, v = item.split('=', 1)
        t = type(fields[k].default)
        out[k] = (v.lower() in ('1', 'true', 'yes')) if t is bool else t(v)
    return out


def load_revolutions(name: str, seed: int = 0, n: int | None = None,
                     t0_ns: int = 1_700_000_000_000_000_000) -> list[SimRevolution]:
    """Revolutions 0..n-1 of a scenario (all of its duration when ``n`` is None)."""
    path = scenario_path(name)
    cache = Path(os.environ.get('CW_SIM_CACHE', '/tmp/cw_sim_cache')) / cache_key(name, seed,
                                                                                   t0_ns)
    cache.mkdir(parents=True, exist_ok=True)
    sim = None
    out = []
    total = None
    for k in range(10**9):
        if n is not None and k >= n:
            break
        f = cache / f'{k:05d}.pkl'
        if f.exists():
            out.append(pickle.loads(f.read_bytes()))
            continue
        if sim is None:
            sim = Simulator(load_scenario(path), seed=seed, t0_ns=t0_ns)
            total = sim.n_revolutions()
        if k >= (total if n is None else max(total, n)):
            break
        rev = sim.revolution_index(k)
        objs = rev.truth['objects']
        names = np.array([o['class'] for o in objs] + [''], dtype=object)
        sr = SimRevolution(k, rev.stamp_ns, rev.points, names[rev.object_index], rev.truth)
        f.write_bytes(pickle.dumps(sr, protocol=pickle.HIGHEST_PROTOCOL))
        out.append(sr)
    return out
