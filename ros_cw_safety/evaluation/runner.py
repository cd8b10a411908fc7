"""
The eval runner: the simulator and the whole node graph, through the bring-up, recorded.

1. The simulated graph's bring-up file (``config/sim_graph.yaml``) is specialised for this run:
   a private ROS domain id, free UDP ports for the driver and the fake BlueZ, a private D-Bus
   socket; nodes whose module is not installed yet are left out (the scorecard then says which
   capability is missing). The ``sim`` entry is taken out and started by the runner itself once
   the graph is up, so no revolution is sent before the nodes listen.
2. ``cw-safety bringup`` runs the graph: one OS process per node, over DDS.
3. An in-process recorder (:mod:`ros_cw_safety.evaluation.recorder`) records the outputs with
   receive times; CPU time per node is read from ``/proc/<pid>/stat`` of the bring-up's
   children, from the moment the simulator starts (start-up imports are not per-revolution
   work) to the end of the run.
4. The sensor stream runs for the scenario's duration at the sensor's real rate. By default the
   simulator renders the run into files first and :mod:`ros_cw_safety.evaluation.prerendered`
   then sends them on time (ray casting cannot keep real time on a loaded machine; sending
   can); ``live`` lets ``cw-safety sim --udp`` stream while it renders, ``fast`` sends as fast
   as it renders.

Scenario-derived installation parameters (:func:`scenario_parameters`: sensor height,
mounting, machine offset, BLE antenna, a scenario's own zones file) are merged under the
bring-up file's own values, and ``--set`` overrides on top.

Everything is left in the output folder: ``graph.yaml`` (the effective bring-up), ``graph.log``,
``render.log`` and ``replay.log`` (or ``sim.log``), ``truth.jsonl`` and ``recording.jsonl``
(the scorecard's inputs).
"""

from __future__ import annotations

import fcntl
import importlib.util
import math
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml
from ros_cw_safety.errors import CwSafetyError
from ros_cw_safety.evaluation.scorecard import Recording
from ros_cw_safety.rosenv import config_dir, ros_environment

# Defaults written in config/sim_graph.yaml that the runner replaces with this run's values,
# wherever they appear (parameters, commands, environment).
DEFAULT_DRIVER_PORT = 2368
DEFAULT_POSITION_PORT = 2369
DEFAULT_BLE_ENDPOINT = '127.0.0.1:47110'
DEFAULT_BUS_SOCKET = '/tmp/cw_safety_sim_bluez.sock'
SIM_NODE = 'sim'
# Helpers that only make sense next to a node (the fake BlueZ feeds ble_scanner).
_REQUIRES = {'fake_bluez': 'ble_scanner'}
_EVAL_DOMAINS = range(200, 233)  # tests use 100..199
_LOCK_DIR = Path('/tmp/cw_safety_test_domains')
_CLK_TCK = os.sysconf('SC_CLK_TCK')


class EvalError(CwSafetyError):
    """The eval run could not be carried out (graph died, simulator missing, ...)."""


@dataclass(frozen=True)
class RunOptions:
    """One eval run."""

    scenario: str
    out_dir: Path
    duration_s: float | None = None
    fast: bool = False
    graph_file: Path | None = None
    ready_timeout_s: float = 40.0
    drain_s: float = 2.0
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)  # node -> parameters
    live: bool = False  # the simulator streams while it renders (else: render, then send)
    log: Callable[[str], None] = print


@dataclass
class RunResult:
    """What a run left behind."""

    truth_path: Path
    recording_path: Path
    recording: Recording
    nodes: list[str]
    left_out: list[str]
    warnings: list[str] = field(default_factory=list)
    wall_s: float = 0.0


# --- bring-up file --------------------------------------------------------------------------
def allocate_domain() -> tuple[int, Any]:
    """A ROS domain id nobody else holds, and its lock file (keep it open for the run)."""
    _LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(_EVAL_DOMAINS)
    for i in range(len(_EVAL_DOMAINS)):
        dom = _EVAL_DOMAINS[(start + i) % len(_EVAL_DOMAINS)]
        fh = open(_LOCK_DIR / f'{dom}.lock', 'w')  # noqa: SIM115 - held for the run
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return dom, fh
        except BlockingIOError:
            fh.close()
    raise EvalError('no free ROS domain id for the eval run')


def free_udp_port() -> int:
    """A UDP port free on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _module_of(spec: dict) -> str | None:
    if spec.get('executable'):
        return f'ros_cw_safety.nodes.{spec["executable"]}'
    if spec.get('module'):
        return str(spec['module'])
    cmd = [str(x) for x in spec.get('command') or []]
    if '-m' in cmd[:-1]:
        return cmd[cmd.index('-m') + 1]
    if cmd and cmd[0] == 'cw-safety' and len(cmd) > 1:
        return {'sim': 'ros_cw_safety.sim.command'}.get(cmd[1])
    return None


def module_exists(name: str) -> bool:
    """True when a module can be imported (without importing it)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _replace(obj: Any, table: dict[Any, Any]) -> Any:
    if isinstance(obj, dict):
        return {k: _replace(v, table) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_replace(v, table) for v in obj]
    if isinstance(obj, str):
        for old, new in table.items():
            obj = obj.replace(str(old), str(new))
        return obj
    if isinstance(obj, int) and not isinstance(obj, bool) and obj in table:
        return table[obj]
    return obj


def set_option(cmd: list[str], option: str, value: str | None) -> list[str]:
    """``cmd`` with ``option value`` set (replaced if present, appended if not; None: flag)."""
    out = list(cmd)
    if option in out:
        i = out.index(option)
        if value is not None:
            if i + 1 < len(out) and not out[i + 1].startswith('--'):
                out[i + 1] = value
            else:
                out.insert(i + 1, value)
        return out
    return out + [option] + ([] if value is None else [value])


@dataclass
class GraphPlan:
    """The effective bring-up of one run, and the simulator's command."""

    bringup: dict
    sim_command: list[str]
    nodes: list[str]  # ROS node names of the graph
    left_out: list[str]


def plan_graph(graph: dict, *, scenario: str, duration_s: float | None, truth_path: Path,
               driver_port: int, ble_endpoint: str, bus_socket: str, fast: bool = False,
               position_port: int | None = None,
               exists: Callable[[str], bool] = module_exists) -> GraphPlan:
    """Specialise the simulated graph's bring-up mapping for one run."""
    graph = _replace(graph, {DEFAULT_DRIVER_PORT: driver_port,
                             DEFAULT_POSITION_PORT: position_port or driver_port + 1,
                             DEFAULT_BLE_ENDPOINT: ble_endpoint,
                             DEFAULT_BUS_SOCKET: bus_socket})
    nodes = dict(graph.get('nodes') or {})
    sim = nodes.pop(SIM_NODE, None)
    if sim is None or not sim.get('command'):
        raise EvalError(f'the bring-up file has no "{SIM_NODE}" node with a command')
    left_out = []
    kept: dict[str, dict] = {}
    for name, spec in nodes.items():
        spec = spec or {}
        if not spec.get('enabled', True):
            continue
        mod = _module_of(spec)
        if mod is not None and not exists(mod):
            left_out.append(name)
            continue
        kept[name] = spec
    for name, needs in _REQUIRES.items():
        if name in kept and needs not in kept:
            kept.pop(name)
            left_out.append(name)
    for spec in kept.values():
        cmd = spec.get('command')
        if cmd and str(cmd[0]) in ('python', 'python3'):
            spec['command'] = [sys.executable, *[str(x) for x in cmd[1:]]]
    sim_mod = _module_of(sim)
    if sim_mod is not None and not exists(sim_mod):
        raise EvalError('the simulator (ros_cw_safety.sim) is not installed; '
                        '`cw-safety eval` needs it')
    cmd = [str(x) for x in sim['command']]
    if cmd[0] == 'cw-safety':
        cmd = [sys.executable, '-m', 'ros_cw_safety.cli', *cmd[1:]]
    elif cmd[0] in ('python', 'python3'):
        cmd[0] = sys.executable
    cmd = set_option(cmd, '--scenario', scenario)
    cmd = set_option(cmd, '--truth', str(truth_path))
    if duration_s is not None:
        cmd = set_option(cmd, '--duration', f'{duration_s:g}')
    if fast:
        cmd = set_option(cmd, '--fast', None)
    ros_nodes = [n for n, s in kept.items() if s.get('executable') or s.get('module')]
    return GraphPlan({'bringup': graph.get('bringup') or {}, 'nodes': kept}, cmd, ros_nodes,
                     left_out)


# --- parameters that depend on the scenario -------------------------------------------------
def scenario_parameters(scenario: str) -> dict[str, dict[str, Any]]:
    """
    Node parameters a site engineer would set for this installation, from the scenario.

    The mounting (fixed at the site edge, or on the swinging upper structure), the sensor's
    height, where the machine stands relative to the sensor and where the BLE antenna is: what
    is measured once when the system is installed. Per node, nested like ``ros__parameters``.
    """
    from ros_cw_safety.sim.scenario import load_scenario
    from ros_cw_safety.sim.scene import Scene

    scn = load_scenario(scenario)
    state = Scene(scn).state(0.0)
    sx, sy, sz, syaw = (float(v) for v in state.sensor)
    height = sz - float(scn.terrain_height(sx, sy))
    on_machine = scn.sensor.mount == 'machine' and state.machine is not None
    out: dict[str, dict[str, Any]] = {
        'extraction': {
            'ground': {'sensor_height_m': round(height, 3)},
            'machine': {'on_machine': on_machine},
            'background': {'mode': 'odometry' if on_machine else 'fixed'},
        },
        # A scanner on a pole at the site edge does not move: hold its pose.
        'odometry': {'odometry': {'fixed_mount': scn.sensor.mount == 'fixed'}},
    }
    # The antenna in the sensor frame at the start (odom == the first revolution's velodyne).
    rx, ry = float(state.receiver[0]) - sx, float(state.receiver[1]) - sy
    c, s_ = math.cos(syaw), math.sin(syaw)
    out['identity_fusion'] = {'antenna_x_m': round(c * rx + s_ * ry, 3),
                              'antenna_y_m': round(-s_ * rx + c * ry, 3)}
    # A site-specific zones file shipped for this scenario (e.g. the elevator hall's doors,
    # buttons and chairs) replaces the default construction-site zones.
    zones = config_dir() / f'zones_{scn.name}.yaml'
    if zones.is_file():
        out['geofence'] = {'zones_file': zones.name}
    m = state.machine
    if m is not None and scn.machine is not None:
        reach = float(scn.machine.reach_m)
        # The sensor relative to the swing centre in the upper structure's frame (for a fixed
        # scanner: in the frame of the heading at the start; the bucket track gives the swing).
        h = m.upper_yaw
        dx, dy = sx - m.x, sy - m.y
        off_x = math.cos(h) * dx + math.sin(h) * dy
        off_y = -math.sin(h) * dx + math.cos(h) * dy
        yaw_off = math.remainder(syaw - h, 2 * math.pi)
        out.setdefault('geofence', {})['machine'] = {
            'sensor_offset_x_m': round(off_x, 3), 'sensor_offset_y_m': round(off_y, 3),
            'sensor_yaw_offset_rad': round(yaw_off, 4), 'max_reach_m': round(reach, 3)}
        if on_machine:
            arm_az = math.degrees(-yaw_off)
            dist = math.hypot(off_x, off_y)
            out['extraction']['machine'].update({
                'arm_azimuth_deg': round(math.remainder(arm_az, 360.0), 2),
                'reach_max_m': round(reach + dist + 0.5, 2),
                # The boom's vertical plane (the simulator's boom foot 0.25 m right of the
                # swing centre) relative to the sensor, and the corridor round it.
                'front_offset_m': round(-0.25 - off_y, 3), 'front_half_width_m': 0.6})
    return out


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merge(out.get(k) or {}, v) if isinstance(v, dict) else v
    return out


def apply_parameters(plan: GraphPlan, params: dict[str, dict[str, Any]]) -> None:
    """Merge per-node parameters into the plan (the file's own values are kept where set)."""
    for name, extra in params.items():
        spec = plan.bringup['nodes'].get(name)
        if spec is None:
            continue
        # The bring-up file wins: what is written there was chosen on purpose.
        spec['ros__parameters'] = _merge(extra, spec.get('ros__parameters') or {})


# --- CPU from /proc ------------------------------------------------------------------------
def proc_cpu_s(pid: int) -> float | None:
    """CPU time (utime + stime) of a process in seconds (None when it is gone)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK  # fields 14 and 15 of stat(5)


def _ppid(pid: int) -> int | None:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return int(f.read().rsplit(')', 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def process_name(pid: int) -> str:
    """The graph name of a process: its ROS node name (__node:=), -m module, or program."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            argv = [a.decode(errors='replace') for a in f.read().split(b'\0') if a]
    except OSError:
        return f'pid{pid}'
    for a in argv:
        m = re.match(r'^__node:=(\w+)$', a)
        if m:
            return m.group(1)
    if '-m' in argv[:-1]:
        return argv[argv.index('-m') + 1].rsplit('.', 1)[-1]
    return Path(argv[0]).name if argv else f'pid{pid}'


def descendants(root: int) -> list[int]:
    """Every live descendant of ``root`` (children first)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            pp = _ppid(int(entry))
            if pp is not None:
                children.setdefault(pp, []).append(int(entry))
    out, todo = [], list(children.get(root, []))
    while todo:
        p = todo.pop(0)
        out.append(p)
        todo.extend(children.get(p, []))
    return out


class CpuMeter:
    """CPU seconds per process of a tree, between :meth:`start` and the last :meth:`sample`."""

    def __init__(self, root: int) -> None:
        self._root = root
        self._base: dict[int, float] = {}
        self._last: dict[int, float] = {}
        self._names: dict[int, str] = {}
        self._started = False

    def sample(self) -> None:
        """Read every live process's CPU time (call about once a second)."""
        for pid in descendants(self._root):
            cpu = proc_cpu_s(pid)
            if cpu is None:
                continue
            if pid not in self._names:
                self._names[pid] = process_name(pid)
                # A process born after start() counts from zero.
                self._base.setdefault(pid, 0.0 if self._started else cpu)
            self._last[pid] = cpu

    def start(self) -> None:
        """Take the baseline now."""
        self.sample()
        self._base = dict(self._last)
        self._started = True

    def per_name(self) -> dict[str, float]:
        """CPU seconds used since :meth:`start`, summed per process name."""
        out: dict[str, float] = {}
        for pid, cpu in self._last.items():
            name = self._names[pid]
            out[name] = out.get(name, 0.0) + max(0.0, cpu - self._base.get(pid, cpu))
        return out


_SIM_SUMMARY = re.compile(
    r'(?P<revolutions>\d+) revolutions, (?P<packets>\d+) packets, (?P<adverts>\d+) '
    r'advertisements in (?P<wall_s>[\d.]+) s wall \((?P<rev_per_s>[\d.]+) revolutions/s of '
    r'compute\)(?:.*?; (?P<late_packets>\d+) late packets)?')


_REPLAY_SUMMARY = re.compile(
    r'replay: (?P<revolutions>\d+) revolutions, (?P<packets>\d+) packets, (?P<adverts>\d+) '
    r'advertisements in (?P<wall_s>[\d.]+) s wall.*?; (?P<late_packets>\d+) late packets; '
    r'worst (?P<worst_late_ms>[\d.]+) ms late')


def replay_stats(log: Path) -> dict[str, float]:
    """The pre-rendered sender's closing line (packets, late packets, worst lateness)."""
    try:
        found = list(_REPLAY_SUMMARY.finditer(log.read_text(errors='replace')))
    except OSError:
        return {}
    m = found[-1] if found else None
    if m is None:
        return {}
    out = {k: float(v) for k, v in m.groupdict().items()}
    if out.get('packets'):
        out['late_fraction'] = out['late_packets'] / out['packets']
    return out


def prerender_commands(sim_command: list[str], work: Path, truth_path: Path,
                       ) -> tuple[list[str], list[str]]:
    """(render, send) commands: the simulator into files on t0 = 0, then the real-time sender."""
    def value(opt: str) -> str | None:
        return sim_command[sim_command.index(opt) + 1] if opt in sim_command else None

    udp, beacons_udp = value('--udp'), value('--beacons-udp')
    if udp is None:
        raise EvalError('the simulator command in the bring-up file has no --udp HOST:PORT')
    render: list[str] = []
    skip = False
    for i, a in enumerate(sim_command):
        if skip:
            skip = False
            continue
        if a in ('--udp', '--beacons-udp', '--truth', '--pcap', '--bag', '--beacons-out',
                 '--t0-ns'):
            skip = i + 1 < len(sim_command)
            continue
        if a == '--fast':
            continue
        render.append(a)
    render += ['--pcap', str(work / 'sim.pcap'), '--beacons-out', str(work / 'beacons.jsonl'),
               '--truth', str(work / 'truth_t0.jsonl'), '--t0-ns', '0']
    send = [sys.executable, '-m', 'ros_cw_safety.evaluation.prerendered',
            '--pcap', str(work / 'sim.pcap'), '--beacons', str(work / 'beacons.jsonl'),
            '--truth-in', str(work / 'truth_t0.jsonl'), '--truth-out', str(truth_path),
            '--udp', udp]
    if beacons_udp:
        send += ['--beacons-udp', beacons_udp]
    return render, send


def sim_stats(log: Path) -> dict[str, float]:
    """The simulator's closing summary line (packets, late packets, compute rate)."""
    try:
        text = log.read_text(errors='replace')
    except OSError:
        return {}
    found = None
    for m in _SIM_SUMMARY.finditer(text):
        found = m
    if found is None:
        return {}
    out = {k: float(v) for k, v in found.groupdict().items() if v is not None}
    out.setdefault('late_packets', 0.0)
    if out.get('packets'):
        out['late_fraction'] = out['late_packets'] / out['packets']
    return out


# --- the run -------------------------------------------------------------------------------
def _tail(path: Path, n: int = 15) -> str:
    try:
        return '\n'.join(path.read_text(errors='replace').splitlines()[-n:])
    except OSError:
        return ''


def _stop(proc: subprocess.Popen, timeout_s: float) -> None:
    if proc.poll() is not None:
        return
    try:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def _join_domain(env: dict[str, str]) -> None:
    """Put this process's rclpy on the graph's domain and transports (the recorder)."""
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION',
                'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        os.environ[key] = env[key]
    os.environ.pop('ROS_LOCALHOST_ONLY', None)


def run_graph(opts: RunOptions) -> RunResult:
    """Run the scenario through the graph; return the recording and the truth's path."""
    from ros_cw_safety.evaluation.recorder import GraphRecorder

    out = Path(opts.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    graph_file = Path(opts.graph_file) if opts.graph_file else config_dir() / 'sim_graph.yaml'
    try:
        graph = yaml.safe_load(graph_file.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise EvalError(f'{graph_file}: cannot read the simulated graph: {err}') from err
    truth_path = out / 'truth.jsonl'
    if truth_path.exists():
        truth_path.unlink()
    domain, lock = allocate_domain()
    tmp = tempfile.TemporaryDirectory(prefix='cw_safety_eval_')
    plan = plan_graph(
        graph, scenario=opts.scenario, duration_s=opts.duration_s, truth_path=truth_path,
        driver_port=free_udp_port(), position_port=free_udp_port(),
        ble_endpoint=f'127.0.0.1:{free_udp_port()}',
        bus_socket=str(Path(tmp.name) / 'bluez.sock'), fast=opts.fast)
    plan.bringup['bringup'] = dict(plan.bringup['bringup'], domain_id=domain)
    try:
        apply_parameters(plan, scenario_parameters(opts.scenario))
    except CwSafetyError:
        raise
    except Exception as err:  # noqa: BLE001 - a scenario the simulator will refuse clearly
        opts.log(f'eval: no scenario-derived parameters ({err})')
    for name, params in opts.overrides.items():
        spec = plan.bringup['nodes'].get(name)
        if spec is None:
            raise EvalError(f'--set {name}.…: no node {name!r} in this graph '
                            f'(nodes: {", ".join(plan.bringup["nodes"])})')
        spec['ros__parameters'] = _merge(spec.get('ros__parameters') or {}, params)
    graph_yaml = out / 'graph.yaml'
    graph_yaml.write_text(yaml.safe_dump(plan.bringup, sort_keys=False))
    if plan.left_out:
        opts.log(f'eval: not built yet, left out: {", ".join(plan.left_out)}')
    env = ros_environment(domain, str(plan.bringup['bringup'].get('discovery_range',
                                                                    'localhost')))
    t_wall = time.monotonic()
    sender_cmd = plan.sim_command
    prerendered = not (opts.live or opts.fast)
    if prerendered:
        render_cmd, sender_cmd = prerender_commands(plan.sim_command, Path(tmp.name), truth_path)
        opts.log(f'eval: rendering the simulation first: {" ".join(render_cmd[3:])}')
        t_r = time.monotonic()
        with open(out / 'render.log', 'w') as render_log:
            try:
                rc = subprocess.run(render_cmd, env=dict(os.environ), stdin=subprocess.DEVNULL,
                                    stdout=render_log, stderr=subprocess.STDOUT,
                                    timeout=120.0 + 10.0 * (opts.duration_s or 600.0)).returncode
            except subprocess.TimeoutExpired as err:
                tmp.cleanup()
                lock.close()
                raise EvalError('rendering the simulation took too long') from err
        if rc != 0:
            tmp.cleanup()
            lock.close()
            raise EvalError(f'the simulator failed (exit {rc}):\n{_tail(out / "render.log")}')
        opts.log(f'eval: rendered in {time.monotonic() - t_r:.1f} s; now the graph, at the '
                 'sensor\'s real rate')
    graph_log = open(out / 'graph.log', 'w')  # noqa: SIM115 - closed in finally
    sim_log = open(out / ('replay.log' if prerendered else 'sim.log'), 'w')  # noqa: SIM115
    bringup = subprocess.Popen(
        [sys.executable, '-m', 'ros_cw_safety.cli', 'bringup', '--config', str(graph_yaml)],
        env=env, stdin=subprocess.DEVNULL, stdout=graph_log, stderr=subprocess.STDOUT,
        start_new_session=True)
    recorder = None
    sim = None
    try:
        _join_domain(env)
        recorder = GraphRecorder(domain)
        opts.log(f'eval: graph of {len(plan.nodes)} nodes starting on domain {domain} '
                 f'({", ".join(plan.nodes) or "no nodes"})')
        deadline = time.monotonic() + opts.ready_timeout_s
        waiting = set(plan.nodes)
        while waiting and time.monotonic() < deadline:
            if bringup.poll() is not None:
                raise EvalError(f'the graph stopped during start-up (exit {bringup.returncode}):'
                                f'\n{_tail(out / "graph.log")}')
            waiting -= recorder.diagnostics_from()
            time.sleep(0.2)
        if waiting:
            opts.log(f'eval: no health report yet from {", ".join(sorted(waiting))}; going on')
        meter = CpuMeter(bringup.pid)
        meter.start()
        opts.log(f'eval: {"sender" if prerendered else "simulator"}: '
                 f'{" ".join(sender_cmd[1:])}')
        sim = subprocess.Popen(sender_cmd, env=env, stdin=subprocess.DEVNULL,
                               stdout=sim_log, stderr=subprocess.STDOUT, start_new_session=True)
        t_sim = time.monotonic()
        limit = 60.0 + 3.0 * (opts.duration_s or 600.0)
        sim_rusage = None
        while True:
            pid, status, rusage = os.wait4(sim.pid, os.WNOHANG)
            if pid:
                sim.returncode = os.waitstatus_to_exitcode(status)
                sim_rusage = rusage
                break
            if time.monotonic() - t_sim > limit:
                _stop(sim, 5.0)
                raise EvalError(f'the simulator ran past {limit:.0f} s; stopped')
            if bringup.poll() is not None:
                raise EvalError(f'the graph stopped while running (exit {bringup.returncode}):'
                                f'\n{_tail(out / "graph.log")}')
            meter.sample()
            time.sleep(0.5)
        sim_wall = time.monotonic() - t_sim
        if sim.returncode != 0:
            log_name = 'replay.log' if prerendered else 'sim.log'
            raise EvalError(f'the simulator failed (exit {sim.returncode}):\n'
                            f'{_tail(out / log_name)}')
        time.sleep(opts.drain_s)  # the last revolutions through the graph
        meter.sample()
    finally:
        if sim is not None and sim.returncode is None:
            _stop(sim, 5.0)
        _stop(bringup, 20.0)
        if recorder is not None:
            recorder.close()
        graph_log.close()
        sim_log.close()
        tmp.cleanup()
        lock.close()
    cpu = meter.per_name()
    rec = recorder.recording
    rec.nodes = list(plan.nodes)
    rec.cpu_s = {n: cpu.get(n, 0.0) for n in plan.nodes}
    rec.meta = {
        'scenario': opts.scenario,
        'duration_s': opts.duration_s,
        'fast': opts.fast,
        'domain_id': domain,
        'left_out': plan.left_out,
        'warnings': recorder.warnings,
        'counts': recorder.counts,
        'cpu_s_other': {n: v for n, v in cpu.items() if n not in plan.nodes},
        'sim_cpu_s': (sim_rusage.ru_utime + sim_rusage.ru_stime) if sim_rusage else None,
        'sim_wall_s': sim_wall,
        'sim_command': plan.sim_command,
        'sender_command': sender_cmd,
        'overrides': opts.overrides,
        'parameters': {n: s.get('ros__parameters') or {} for n, s in
                       plan.bringup['nodes'].items()},
    }
    rec.meta['mode'] = 'prerendered' if prerendered else ('fast' if opts.fast else 'live')
    rec.meta['sim_stats'] = sim_stats(out / ('render.log' if prerendered else 'sim.log'))
    if prerendered:
        rec.meta['replay_stats'] = replay_stats(out / 'replay.log')
    rec_path = out / 'recording.jsonl'
    rec.save(rec_path)
    if not truth_path.exists():
        raise EvalError(f'the simulator wrote no ground truth ({truth_path})')
    return RunResult(truth_path, rec_path, rec, plan.nodes, plan.left_out, recorder.warnings,
                     time.monotonic() - t_wall)
