"""
``cw-safety bringup``: start the graph from one YAML file and supervise it.

The supervisor process also runs a small rclpy node, ``bringup``, that reports every managed
process (running, restarts, last exit code) on /diagnostics at 1 Hz and at once on a restart.
"""

from __future__ import annotations

import argparse
import os
import signal
import threading
import time
from pathlib import Path

from ros_cw_safety.bringup.config import load_bringup
from ros_cw_safety.bringup.supervisor import Supervisor
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.rosenv import config_dir, ros_environment


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``cw-safety bringup``."""
    p.add_argument('--config', default=None,
                   help='bring-up YAML (default: config/site.yaml of the package)')
    p.add_argument('--duration', type=float, default=None,
                   help='stop the graph after this many seconds (default: run until Ctrl-C)')
    p.add_argument('--domain-id', type=int, default=None,
                   help='override bringup.domain_id')
    p.add_argument('--no-report', action='store_true',
                   help='do not run the /diagnostics reporter node')


class _Reporter:
    """rclpy side of the bring-up: publishes supervisor state on /diagnostics."""

    def __init__(self, supervisor: Supervisor) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from ros_cw_safety.ros.diagnostics import ERROR, OK, WARN, HealthReporter, make_status

        self._rclpy = rclpy
        self._sup = supervisor
        self._ok, self._warn, self._error = OK, WARN, ERROR
        self._make_status = make_status
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self._node = rclpy.create_node('bringup', context=self._context)
        self._health = HealthReporter(self._node, 'bringup', extra=self._process_statuses)
        self._health.on_publish(self._summary)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception:  # noqa: BLE001 - shutdown races end the spin; nothing to report
            pass

    def _summary(self) -> tuple[int, str, dict]:
        procs = self._sup.processes.values()
        running = sum(mp.pid is not None for mp in procs)
        restarts = sum(mp.restarts for mp in procs)
        level = self._ok if running == len(self._sup.processes) else self._warn
        return level, f'{running}/{len(self._sup.processes)} running', {
            'running': running, 'restarts': restarts}

    def _process_statuses(self) -> list:
        out = []
        for name, mp in self._sup.processes.items():
            alive = mp.pid is not None
            level = self._ok if alive else (self._warn if mp.finished else self._error)
            msg = 'running' if alive else ('finished' if mp.finished else 'restarting')
            if mp.restarts and alive:
                msg = f'running (restarted {mp.restarts}x)'
            out.append(self._make_status(
                f'bringup/{name}', level, msg,
                {'pid': mp.pid or 0, 'restarts': mp.restarts,
                 'last_exit_code': '' if mp.last_exit_code is None else mp.last_exit_code,
                 'last_event': mp.events[-1] if mp.events else ''},
                hardware_id='bringup'))
        return out

    def publish_now(self) -> None:
        """Publish at once (called on a restart event)."""
        try:
            self._health.publish()
        except Exception:  # noqa: BLE001 - a report racing shutdown must not stop the graph
            pass

    def close(self) -> None:
        """Stop the reporter node."""
        self._executor.shutdown(timeout_sec=1.0)
        self._node.destroy_node()
        self._rclpy.try_shutdown(context=self._context)
        self._thread.join(timeout=2.0)


def run(args: argparse.Namespace) -> int:
    """Run the graph until Ctrl-C/SIGTERM, --duration, an exit_with process, or a fatal error."""
    path = Path(args.config) if args.config else config_dir() / 'site.yaml'
    cfg = load_bringup(path)
    domain = cfg.domain_id if args.domain_id is None else args.domain_id
    env = ros_environment(domain, cfg.discovery_range, cfg.fastdds_profile)
    # The reporter's own rclpy must join the same domain with the same transports.
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION',
                'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        os.environ[key] = env[key]
    os.environ.pop('ROS_LOCALHOST_ONLY', None)

    stop = threading.Event()
    reporter: _Reporter | None = None

    def on_event(name: str, text: str) -> None:
        if reporter is not None and ('restart' in text or 'died' in text):
            reporter.publish_now()

    sup = Supervisor(cfg, env, on_event=on_event)

    def request_stop(signum: int, frame: object) -> None:
        stop.set()

    old_int = signal.signal(signal.SIGINT, request_stop)
    old_term = signal.signal(signal.SIGTERM, request_stop)
    sup.log('bringup', f'domain {domain}, discovery {cfg.discovery_range}, '
                       f'{len(cfg.nodes)} processes from {path}')
    code = 0
    try:
        if not args.no_report:
            reporter = _Reporter(sup)
        sup.start()
        t_end = None if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set():
            sup.poll()
            if sup.fatal:
                sup.log('bringup', f'stopping: {sup.fatal}')
                code = 2
                break
            if sup.exit_requested:
                mp = sup.processes[sup.exit_requested]
                code = 0 if mp.last_exit_code == 0 else 1
                break
            if sup.all_finished():
                break
            if t_end is not None and time.monotonic() >= t_end:
                break
            stop.wait(0.1)
    finally:
        sup.log('bringup', 'stopping all nodes')
        t0 = time.monotonic()
        sup.stop()
        if reporter is not None:
            reporter.close()
        sup.log('bringup', f'stopped in {time.monotonic() - t0:.2f} s')
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    if code == 2:
        raise ConfigError(sup.fatal or 'configuration error')
    return code
