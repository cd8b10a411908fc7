"""
Process supervisor of the bring-up (pure: no rclpy).

Each node runs as its own OS process in its own process group, its output prefixed with its
name. A process that dies is restarted with exponential backoff; a config error (exit code 2)
is not retried and stops the graph, since restarting cannot fix it. ``stop()`` sends SIGINT to
every group, waits ``stop_timeout_s``, then SIGKILLs what is left; children also get SIGTERM
from the kernel if the supervisor itself dies (PR_SET_PDEATHSIG), so no orphan survives.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, TextIO

import yaml
from ros_cw_safety.bringup.config import BringupConfig, NodeSpec
from ros_cw_safety.errors import EXIT_CONFIG_ERROR

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    os.setsid()
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def node_command(spec: NodeSpec, params_file: Path | None, use_sim_time: bool) -> list[str]:
    """The argv that starts one node (python -m for node modules and the cw-safety CLI)."""
    if not spec.is_ros_node:
        cmd = list(spec.command)
        # The graph runs in the bring-up's own environment (.venv), whatever PATH says.
        if cmd[0] == 'cw-safety':
            cmd = [sys.executable, '-m', 'ros_cw_safety.cli', *cmd[1:]]
        elif cmd[0] in ('python', 'python3'):
            cmd[0] = sys.executable
        return cmd
    cmd = [sys.executable, '-m', spec.executable, '--ros-args',
           '-r', f'__node:={spec.name}']
    if spec.namespace:
        cmd += ['-r', f'__ns:=/{spec.namespace.strip("/")}']
    if params_file is not None:
        cmd += ['--params-file', str(params_file)]
    if use_sim_time:
        cmd += ['-p', 'use_sim_time:=true']
    for src, dst in spec.remaps.items():
        cmd += ['-r', f'{src}:={dst}']
    return cmd


@dataclass
class ManagedProcess:
    """State of one supervised node."""

    spec: NodeSpec
    proc: subprocess.Popen | None = None
    started_at: float = 0.0
    restarts: int = 0
    last_exit_code: int | None = None
    next_start_at: float = 0.0
    backoff_s: float = 0.0
    finished: bool = False
    reader: threading.Thread | None = None
    events: list[str] = field(default_factory=list)

    @property
    def pid(self) -> int | None:
        """PID of the running process, if any."""
        return self.proc.pid if self.proc is not None and self.proc.poll() is None else None


class Supervisor:
    """Starts, watches, restarts and stops the processes of a bring-up config."""

    def __init__(
        self,
        config: BringupConfig,
        env: dict[str, str],
        *,
        out: TextIO = sys.stdout,
        on_event: Callable[[str, str], None] | None = None,
    ) -> None:
        self.config = config
        self._env = env
        self._out = out
        self._out_lock = threading.Lock()
        self._on_event = on_event
        self._tmp = tempfile.TemporaryDirectory(prefix='cw_safety_bringup_')
        self.processes = {spec.name: ManagedProcess(spec) for spec in config.nodes}
        self.fatal: str | None = None
        self.exit_requested: str | None = None

    # -- output --------------------------------------------------------------------------
    def log(self, name: str, line: str) -> None:
        """Print one line with the node's name in front."""
        with self._out_lock:
            self._out.write(f'[{name}] {line}\n')
            self._out.flush()

    def _event(self, name: str, text: str) -> None:
        self.log('bringup', f'{name}: {text}')
        self.processes[name].events.append(text)
        if self._on_event is not None:
            self._on_event(name, text)

    def _pump(self, name: str, stream: TextIO) -> None:
        for line in iter(stream.readline, ''):
            self.log(name, line.rstrip('\n'))
        stream.close()

    # -- lifecycle -----------------------------------------------------------------------
    def _params_file(self, spec: NodeSpec) -> Path | None:
        if not spec.is_ros_node or not spec.parameters:
            return None
        path = Path(self._tmp.name) / f'{spec.name}.yaml'
        path.write_text(yaml.safe_dump({'/**': {'ros__parameters': spec.parameters}}))
        return path

    def _start(self, mp: ManagedProcess) -> None:
        spec = mp.spec
        cmd = node_command(spec, self._params_file(spec), self.config.use_sim_time)
        env = dict(self._env, **spec.env)
        mp.proc = subprocess.Popen(
            cmd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            preexec_fn=_die_with_parent,
        )
        mp.started_at = time.monotonic()
        mp.reader = threading.Thread(target=self._pump, args=(spec.name, mp.proc.stdout),
                                     daemon=True)
        mp.reader.start()
        self._event(spec.name, f'started pid {mp.proc.pid}')

    def start(self) -> None:
        """Start every process."""
        for mp in self.processes.values():
            self._start(mp)

    def poll(self) -> None:
        """Reap exited processes and restart them per policy; call about every 0.1 s."""
        now = time.monotonic()
        cfg = self.config
        for name, mp in self.processes.items():
            if mp.finished:
                continue
            if mp.proc is None:
                if now >= mp.next_start_at:
                    mp.restarts += 1
                    self._start(mp)
                    self._event(name, f'restarted (restart #{mp.restarts})')
                continue
            code = mp.proc.poll()
            if code is None:
                if mp.backoff_s and now - mp.started_at > cfg.stable_after_s:
                    mp.backoff_s = 0.0
                continue
            mp.last_exit_code = code
            mp.proc = None
            if mp.reader is not None:
                mp.reader.join(timeout=1.0)
            if code == EXIT_CONFIG_ERROR and mp.spec.is_ros_node:
                self._event(name, 'exited with a configuration error; not restarting')
                self.fatal = f'{name}: configuration error'
                mp.finished = True
                continue
            if mp.spec.exit_with:
                self._event(name, f'exited with code {code}; stopping the graph (exit_with)')
                self.exit_requested = name
                mp.finished = True
                continue
            policy = mp.spec.restart
            if policy == 'never' or (policy == 'on_failure' and code == 0):
                self._event(name, f'exited with code {code}; not restarting ({policy})')
                mp.finished = True
                continue
            mp.backoff_s = (
                cfg.backoff_initial_s if not mp.backoff_s
                else min(mp.backoff_s * 2.0, cfg.backoff_max_s)
            )
            mp.next_start_at = now + mp.backoff_s
            self._event(name, f'died with code {code}; restarting in {mp.backoff_s:.1f} s')

    def stop(self) -> None:
        """SIGINT every process group, wait, SIGKILL the rest."""
        running = [mp for mp in self.processes.values() if mp.proc is not None]
        for mp in running:
            mp.finished = True
            try:
                os.killpg(mp.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + self.config.stop_timeout_s
        for mp in running:
            remaining = max(0.0, deadline - time.monotonic())
            try:
                mp.proc.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                self.log('bringup', f'{mp.spec.name}: no exit after SIGINT; killing')
                try:
                    os.killpg(mp.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                mp.proc.wait()
            # The group may hold helpers the node started; make sure none outlives us.
            try:
                os.killpg(mp.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            mp.last_exit_code = mp.proc.returncode
            if mp.reader is not None:
                mp.reader.join(timeout=1.0)
            mp.proc = None
        self._tmp.cleanup()

    def all_finished(self) -> bool:
        """True when no process runs or is due to restart."""
        return all(mp.finished for mp in self.processes.values())
