"""
Bring-up file schema (YAML), validated with errors that name the key.

.. code-block:: yaml

    bringup:
      domain_id: 42               # ROS_DOMAIN_ID of every process
      discovery_range: localhost  # ROS_AUTOMATIC_DISCOVERY_RANGE: localhost | subnet | off
      fastdds_profile: fastdds.xml  # relative to the config folder
      use_sim_time: false         # true on replay (/clock)
      backoff_initial_s: 0.5      # restart delay after a crash, doubled per crash ...
      backoff_max_s: 10.0         # ... up to this
      stable_after_s: 30.0        # a node up this long has its backoff reset
      stop_timeout_s: 3.0         # SIGINT -> SIGKILL grace per node
    nodes:
      vlp16_driver:               # node name
        executable: vlp16_driver  # module ros_cw_safety.nodes.<executable>
        # or: module: my_pkg.my_node  (any importable node module run with python -m)
        # or: command: [cw-safety, sim, --scenario, backhoe_swing]  (a non-ROS-node process)
        enabled: true
        namespace: ''
        remaps: {velodyne_points: points}
        restart: on_failure       # on_failure | always | never
        exit_with: false          # true: the graph stops when this process ends
        ros__parameters: {frame_id: velodyne}
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from ros_cw_safety.errors import ConfigError

_NAME_RE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
_RESTART = ('on_failure', 'always', 'never')
_GLOBAL_KEYS = {
    'domain_id', 'discovery_range', 'fastdds_profile', 'use_sim_time',
    'backoff_initial_s', 'backoff_max_s', 'stable_after_s', 'stop_timeout_s',
}
_NODE_KEYS = {
    'executable', 'module', 'command', 'enabled', 'namespace', 'remaps', 'restart', 'exit_with',
    'ros__parameters', 'env',
}


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph."""

    name: str
    executable: str | None = None  # full module path of a ROS node, run with python -m
    command: tuple[str, ...] = ()
    namespace: str = ''
    remaps: dict[str, str] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    restart: str = 'on_failure'
    exit_with: bool = False
    env: dict[str, str] = field(default_factory=dict)

    @property
    def is_ros_node(self) -> bool:
        """True for a node module (gets --ros-args); False for a plain command."""
        return self.executable is not None


@dataclass(frozen=True)
class BringupConfig:
    """The whole graph."""

    nodes: tuple[NodeSpec, ...]
    domain_id: int = 42
    discovery_range: str = 'localhost'
    fastdds_profile: str = 'fastdds.xml'
    use_sim_time: bool = False
    backoff_initial_s: float = 0.5
    backoff_max_s: float = 10.0
    stable_after_s: float = 30.0
    stop_timeout_s: float = 3.0


def _num(section: str, key: str, value: Any, lo: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < lo:
        raise ConfigError(f'{section}.{key}: expected a number >= {lo}, got {value!r}')
    return float(value)


def parse_bringup(data: Any, source: str = '<bringup>') -> BringupConfig:
    """Validate a loaded bring-up mapping."""
    if not isinstance(data, dict):
        raise ConfigError(f'{source}: expected a mapping with "bringup" and "nodes"')
    unknown = set(data) - {'bringup', 'nodes'}
    if unknown:
        raise ConfigError(f'{source}: unknown top-level key {sorted(unknown)[0]!r}')
    glob = data.get('bringup') or {}
    if not isinstance(glob, dict):
        raise ConfigError(f'{source}: bringup: expected a mapping')
    bad = set(glob) - _GLOBAL_KEYS
    if bad:
        raise ConfigError(f'{source}: bringup.{sorted(bad)[0]}: unknown key')
    kwargs: dict[str, Any] = {}
    if 'domain_id' in glob:
        d = glob['domain_id']
        if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d <= 232:
            raise ConfigError(f'{source}: bringup.domain_id: expected 0..232, got {d!r}')
        kwargs['domain_id'] = d
    if 'discovery_range' in glob:
        r = glob['discovery_range']
        if r not in ('localhost', 'subnet', 'off', 'system_default'):
            raise ConfigError(
                f'{source}: bringup.discovery_range: expected localhost | subnet | off | '
                f'system_default, got {r!r}'
            )
        kwargs['discovery_range'] = r
    if 'fastdds_profile' in glob:
        kwargs['fastdds_profile'] = str(glob['fastdds_profile'])
    if 'use_sim_time' in glob:
        if not isinstance(glob['use_sim_time'], bool):
            raise ConfigError(f'{source}: bringup.use_sim_time: expected true or false')
        kwargs['use_sim_time'] = glob['use_sim_time']
    for key in ('backoff_initial_s', 'backoff_max_s', 'stable_after_s', 'stop_timeout_s'):
        if key in glob:
            kwargs[key] = _num(f'{source}: bringup', key, glob[key], 0.0)

    nodes_in = data.get('nodes')
    if not isinstance(nodes_in, dict) or not nodes_in:
        raise ConfigError(f'{source}: nodes: expected a non-empty mapping of node name -> spec')
    nodes = []
    for name, spec in nodes_in.items():
        where = f'{source}: nodes.{name}'
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise ConfigError(f'{where}: node names are letters, digits and _, got {name!r}')
        spec = spec or {}
        if not isinstance(spec, dict):
            raise ConfigError(f'{where}: expected a mapping')
        bad = set(spec) - _NODE_KEYS
        if bad:
            raise ConfigError(f'{where}.{sorted(bad)[0]}: unknown key')
        if not spec.get('enabled', True):
            continue
        exe, mod, cmd = spec.get('executable'), spec.get('module'), spec.get('command')
        if sum(x is not None for x in (exe, mod, cmd)) != 1:
            raise ConfigError(f'{where}: give exactly one of executable, module or command')
        if exe is not None:
            if not isinstance(exe, str) or not _NAME_RE.match(exe):
                raise ConfigError(f'{where}.executable: expected a node name, got {exe!r}')
            exe = f'ros_cw_safety.nodes.{exe}'
        if mod is not None:
            if not isinstance(mod, str) or not all(_NAME_RE.match(p) for p in mod.split('.')):
                raise ConfigError(f'{where}.module: expected a dotted module path, got {mod!r}')
            exe = mod
        if cmd is not None and (
            not isinstance(cmd, list) or not cmd or not all(isinstance(c, (str, int, float))
                                                              for c in cmd)
        ):
            raise ConfigError(f'{where}.command: expected a non-empty list of strings')
        restart = spec.get('restart', 'on_failure')
        if restart not in _RESTART:
            raise ConfigError(f'{where}.restart: expected one of {", ".join(_RESTART)}')
        remaps = spec.get('remaps') or {}
        params = spec.get('ros__parameters') or {}
        env = spec.get('env') or {}
        for key, val in (('remaps', remaps), ('ros__parameters', params), ('env', env)):
            if not isinstance(val, dict):
                raise ConfigError(f'{where}.{key}: expected a mapping')
        ns = spec.get('namespace', '') or ''
        if not isinstance(ns, str):
            raise ConfigError(f'{where}.namespace: expected a string')
        nodes.append(
            NodeSpec(
                name=name,
                executable=exe,
                command=tuple(str(c) for c in cmd) if cmd else (),
                namespace=ns,
                remaps={str(k): str(v) for k, v in remaps.items()},
                parameters=dict(params),
                restart=restart,
                exit_with=bool(spec.get('exit_with', False)),
                env={str(k): str(v) for k, v in env.items()},
            )
        )
    if not nodes:
        raise ConfigError(f'{source}: nodes: every node is disabled')
    return BringupConfig(nodes=tuple(nodes), **kwargs)


def load_bringup(path: str | Path) -> BringupConfig:
    """Load and validate a bring-up YAML file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise ConfigError(f'{p}: cannot read bring-up file: {err.strerror}') from err
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f'{p}: invalid YAML: {err}') from err
    return parse_bringup(data, source=str(p))
