"""
The operator display: a node serving a local web page (``cw-safety display``).

The page (ros_cw_safety/web, every asset shipped in the package, nothing fetched) shows a live
bird's-eye view (machine and swing, zones, workers with names and status, bucket), an alert
banner coloured by level with a sound on DANGER, and a watchdog that shows FAULT when alert
messages stop arriving. The stdlib HTTP server runs in its own thread and streams the state as
Server-Sent Events (``/events``; ``/state`` for polling), so the executor never blocks.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import threading
import time
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

import shapely
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from ros_cw_safety import contract as c
from ros_cw_safety.config import meta, validate
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.ros.diagnostics import OK, WARN, HealthReporter, values_dict
from ros_cw_safety.ros.node_main import log_effective_config, main_for, run_node
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.qos import LATCHED_QOS, RELIABLE_QOS
from ros_cw_safety.zones.config import MachineConfig
from ros_cw_safety.zones.geometry import (
    machine_pose_from_sensor,
    polygon_rings,
    yaw_from_quaternion,
)

_ASSETS = {
    '/': ('index.html', 'text/html; charset=utf-8'),
    '/index.html': ('index.html', 'text/html; charset=utf-8'),
    '/app.js': ('app.js', 'text/javascript; charset=utf-8'),
    '/style.css': ('style.css', 'text/css; charset=utf-8'),
}


@dataclass(frozen=True)
class DisplayConfig:
    """Parameters of the ``display`` node."""

    bind_address: str = field(default='127.0.0.1', metadata=meta(
        'Address the web server listens on (127.0.0.1: this PC only; 0.0.0.0: the cab LAN).'))
    port: int = field(default=8080, metadata=meta(
        'TCP port of the page (0: any free port, logged at start).', min=0, max=65535))
    watchdog_s: float = field(default=1.0, metadata=meta(
        'The page shows FAULT when no alert message arrived for this long.', min=0.2, max=30.0))
    heartbeat_s: float = field(default=0.25, metadata=meta(
        'The server pushes the state at least this often (keeps the page watchdog honest).',
        min=0.05, max=5.0))
    view_radius_m: float = field(default=15.0, metadata=meta(
        'Half width of the bird\'s-eye view around the machine.', min=3.0, max=200.0))
    machine: MachineConfig = field(default_factory=MachineConfig)

    def __post_init__(self) -> None:
        validate(self)


def _num(v: str | None) -> float | None:
    try:
        f = float(v) if v is not None else math.nan
    except ValueError:
        return None
    return f if math.isfinite(f) else None


class DisplayState:
    """What the page shows, updated by the node's callbacks, read by the server's threads."""

    def __init__(self, cfg: DisplayConfig) -> None:
        self.cfg = cfg
        self._cond = threading.Condition()
        self._alerts: dict[str, Any] | None = None
        self._alerts_seq = 0
        self._alerts_mono = 0.0
        self._zones: list[dict] = []
        self._tracks: dict[str, list[dict]] = {'tracks': [], 'identified': []}
        self._tracks_mono: dict[str, float] = {'tracks': 0.0, 'identified': 0.0}
        self._machine: dict | None = None
        self._activities: list[dict] = []
        self.version = 0

    def _bump(self) -> None:
        self.version += 1
        self._cond.notify_all()

    def set_alerts(self, msg: DiagnosticArray) -> None:
        """An alert message arrived (the only input that re-arms the watchdog)."""
        overall: dict[str, Any] = {}
        agents = []
        for st in msg.status:
            v = values_dict(st)
            if st.name == c.OVERALL_STATUS_NAME:
                overall = {'level': v.get('level', st.message), 'protection': v.get('protection'),
                           'faults': v.get('faults', ''), 'n_agents': v.get('n_agents'),
                           'machine_state': v.get('machine_state', ''),
                           'stamp_ns': v.get('revolution_stamp_ns')}
            elif st.name.startswith('agent/'):
                agents.append({
                    'track_id': v.get('track_id'), 'worker_id': v.get('worker_id', ''),
                    'worker_name': v.get('worker_name', ''), 'identity': v.get('identity', ''),
                    'level': v.get('level', st.message), 'zone': v.get('zone', ''),
                    'zone_category': v.get('zone_category', ''),
                    'distance_to_bucket_m': _num(v.get('distance_to_bucket_m')),
                    'time_to_entry_s': _num(v.get('time_to_entry_s')),
                    'x': _num(v.get('x_m')), 'y': _num(v.get('y_m')),
                    'status': v.get('status', '')})
        if 'level' not in overall:
            # Not an alert message we understand: that is no evidence of protection.
            return
        overall['agents'] = agents
        with self._cond:
            self._alerts = overall
            self._alerts_seq += 1
            self._alerts_mono = time.monotonic()
            self._bump()

    def set_zones(self, msg: DiagnosticArray) -> None:
        """The latched zones arrived."""
        zones = []
        for st in msg.status:
            v = values_dict(st)
            try:
                geom = shapely.from_wkt(v.get('wkt', ''))
            except shapely.errors.GEOSException:
                continue
            zones.append({'name': v.get('name', st.name), 'category': v.get('category', ''),
                          'alert_level': v.get('alert_level', ''), 'source': v.get('source', ''),
                          'rings': polygon_rings(geom)})
        with self._cond:
            self._zones = zones

    def set_tracks(self, msg: DiagnosticArray, source: str) -> None:
        """Tracks (or identified tracks) arrived."""
        rows = []
        for st in msg.status:
            if not st.name.startswith('track/'):
                continue
            v = values_dict(st)
            x, y = _num(v.get('x_m')), _num(v.get('y_m'))
            if x is None or y is None:
                continue
            rows.append({'id': v.get('id'), 'class': v.get('class', st.message), 'x': x, 'y': y,
                         'status': v.get('status', ''), 'name': v.get('worker_name', ''),
                         'occluded': v.get('occluded') == 'true'})
        with self._cond:
            self._tracks[source] = rows
            self._tracks_mono[source] = time.monotonic()

    def set_odom(self, msg: Odometry) -> None:
        """Odometry arrived: place the machine."""
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        m = self.cfg.machine
        pose = machine_pose_from_sensor(p.x, p.y, yaw, m)
        with self._cond:
            self._machine = {'x': pose.x_m, 'y': pose.y_m, 'yaw': pose.yaw_rad,
                             'sensor_x': p.x, 'sensor_y': p.y,
                             'body_length_m': m.body_length_m, 'body_width_m': m.body_width_m,
                             'tail_swing_radius_m': m.tail_swing_radius_m}

    def set_activities(self, msg: DiagnosticArray) -> None:
        """Activities arrived."""
        acts = []
        for st in msg.status:
            v = values_dict(st)
            if v.get('state') == 'active':
                acts.append({'kind': v.get('kind'), 'agent_id': v.get('agent_id'),
                             'subject': v.get('subject'), 'text': st.message})
        with self._cond:
            self._activities = acts

    def snapshot(self) -> dict[str, Any]:
        """The page's state now (JSON-ready)."""
        with self._cond:
            now = time.monotonic()
            # Identified tracks carry names; fall back to plain tracks when they are stale.
            src = 'identified' if now - self._tracks_mono['identified'] < 1.0 else 'tracks'
            tracks = self._tracks[src]
            bucket = next(({'x': t['x'], 'y': t['y']} for t in tracks if t['class'] == 'bucket'),
                          None)
            return {
                'alerts': self._alerts,
                'alerts_seq': self._alerts_seq,
                'alerts_age_s': (now - self._alerts_mono) if self._alerts_seq else None,
                'zones': self._zones,
                'machine': self._machine,
                'bucket': bucket,
                'tracks': [t for t in tracks if t['class'] != 'bucket'],
                'activities': self._activities,
                'watchdog_s': self.cfg.watchdog_s,
                'view_radius_m': self.cfg.view_radius_m,
                'version': self.version,
            }

    def wait(self, version: int, timeout_s: float) -> int:
        """Block (server thread) until the state moved past ``version`` or the timeout."""
        with self._cond:
            self._cond.wait_for(lambda: self.version != version, timeout=timeout_s)
            return self.version

    def wake(self) -> None:
        """Wake every waiting stream (shutdown)."""
        with self._cond:
            self._bump()


class DisplayServer:
    """The stdlib HTTP server in a daemon thread: static assets, /state and /events (SSE)."""

    def __init__(self, state: DisplayState, bind: str, port: int) -> None:
        self.state = state
        self.stopping = threading.Event()
        self.clients = 0
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = 'HTTP/1.1'

            def log_message(self, fmt: str, *args: Any) -> None:  # quiet: no per-request log
                return

            def do_GET(self) -> None:  # noqa: N802 - http.server's name
                path = self.path.split('?', 1)[0]
                if path in _ASSETS:
                    name, ctype = _ASSETS[path]
                    body = resources.files('ros_cw_safety').joinpath('web', name).read_bytes()
                    self._send(HTTPStatus.OK, ctype, body)
                elif path == '/state':
                    body = json.dumps(server.state.snapshot()).encode()
                    self._send(HTTPStatus.OK, 'application/json', body)
                elif path == '/events':
                    self._stream()
                else:
                    self._send(HTTPStatus.NOT_FOUND, 'text/plain', b'not found\n')

            def _send(self, status: HTTPStatus, ctype: str, body: bytes) -> None:
                self.send_response(status)
                self.send_header('Content-Type', ctype)
                self.send_header('Content-Length', str(len(body)))
                self.send_header('Cache-Control', 'no-store')
                self.end_headers()
                self.wfile.write(body)

            def _stream(self) -> None:
                self.send_response(HTTPStatus.OK)
                self.send_header('Content-Type', 'text/event-stream')
                self.send_header('Cache-Control', 'no-store')
                self.send_header('Connection', 'keep-alive')
                self.end_headers()
                server.clients += 1
                version = -1
                try:
                    while not server.stopping.is_set():
                        snap = server.state.snapshot()
                        version = snap['version']
                        self.wfile.write(b'data: ' + json.dumps(snap).encode() + b'\n\n')
                        self.wfile.flush()
                        server.state.wait(version, server.state.cfg.heartbeat_s)
                except (BrokenPipeError, ConnectionResetError):
                    pass
                finally:
                    server.clients -= 1
                    self.close_connection = True

        self.httpd = ThreadingHTTPServer((bind, port), Handler)
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self.thread = threading.Thread(target=self.httpd.serve_forever, name='display-http',
                                       kwargs={'poll_interval': 0.2}, daemon=True)

    def start(self) -> None:
        """Serve in the background."""
        self.thread.start()

    def stop(self) -> None:
        """Stop serving and end the streams."""
        self.stopping.set()
        self.state.wake()
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=2.0)


class DisplayNode(Node):
    """Subscribes to the graph's outputs and serves them to the operator's browser."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('display', **kwargs)
        self.cfg: DisplayConfig = declare_config(self, DisplayConfig)
        log_effective_config(self, self.cfg)
        self.state = DisplayState(self.cfg)
        try:
            self.server = DisplayServer(self.state, self.cfg.bind_address, self.cfg.port)
        except OSError as err:
            where = f'{self.cfg.bind_address}:{self.cfg.port}'
            msg = f'port: cannot listen on {where} ({err.strerror})'
            raise ConfigError(msg) from err
        self.server.start()
        self.url = f'http://{self.cfg.bind_address}:{self.server.port}/'
        self.get_logger().info(f'operator display at {self.url}')
        self.create_subscription(DiagnosticArray, c.TOPIC_ALERTS, self.state.set_alerts,
                                 RELIABLE_QOS)
        self.create_subscription(DiagnosticArray, c.TOPIC_ZONES, self.state.set_zones,
                                 LATCHED_QOS)
        self.create_subscription(DiagnosticArray, c.TOPIC_TRACKS,
                                 lambda m: self.state.set_tracks(m, 'tracks'), RELIABLE_QOS)
        self.create_subscription(DiagnosticArray, c.TOPIC_IDENTIFIED,
                                 lambda m: self.state.set_tracks(m, 'identified'), RELIABLE_QOS)
        self.create_subscription(Odometry, c.TOPIC_ODOM, self.state.set_odom, RELIABLE_QOS)
        self.create_subscription(DiagnosticArray, c.TOPIC_ACTIVITIES, self.state.set_activities,
                                 RELIABLE_QOS)
        self.health = HealthReporter(self, 'display')
        self.health.on_publish(self._health)

    def _health(self) -> tuple[int, str, dict]:
        snap = self.state.snapshot()
        age = snap['alerts_age_s']
        values = {'url': self.url, 'clients': self.server.clients,
                  'alerts_age_s': round(age, 3) if age is not None else 'never'}
        if age is None or age > self.cfg.watchdog_s:
            return WARN, 'no alert messages: the page shows FAULT', values
        return OK, f'serving {self.server.clients} page(s)', values

    def close(self) -> None:
        """Stop the web server."""
        self.server.stop()


main = main_for(DisplayNode)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``cw-safety display`` options."""
    parser.add_argument('--port', type=int, default=8080, help='TCP port (default 8080)')
    parser.add_argument('--bind', default='127.0.0.1',
                        help='listen address (default 127.0.0.1; 0.0.0.0 for the cab LAN)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the graph (default: the environment\'s)')
    parser.add_argument('--watchdog', type=float, default=1.0,
                        help='seconds without alert messages before the page shows FAULT')


def run(args: argparse.Namespace) -> int:
    """Serve the display until Ctrl-C; returns the exit code."""
    if args.domain_id is not None:
        from ros_cw_safety.rosenv import ros_environment

        os.environ.update(ros_environment(args.domain_id))
    ros_args = ['cw-safety-display', '--ros-args', '-p', f'port:={args.port}',
                '-p', f'bind_address:={args.bind}',
                '-p', f'watchdog_s:={float(args.watchdog)}']
    return run_node(DisplayNode, ros_args)


if __name__ == '__main__':
    main()
