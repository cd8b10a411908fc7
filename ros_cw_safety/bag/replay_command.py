"""
``cw-safety replay BAG``: publish a rosbag2 into the graph (the thin rclpy side of the replay).

Recorded CDR is published as bytes (no deserialization) with the QoS the recorded publishers
offered; velodyne_msgs/VelodyneScan goes through the driver's core to ``velodyne_points``;
/clock carries the bag time so nodes with ``use_sim_time`` keep the recording's timebase.
Interactive terminals get a progress bar and keyboard control (space, s, +, -, q).
"""

from __future__ import annotations

import argparse
import importlib
import os
import select
import signal
import sys
import threading
import time
from typing import Any, Callable

from ros_cw_safety import contract
from ros_cw_safety.bag.reader import Bag, make_typestore, open_bag
from ros_cw_safety.bag.replay import (
    KEY_HELP,
    ROUTE_SCAN,
    Player,
    QosSpec,
    ReplayConfig,
    ReplayProgress,
    ReplayReport,
    Route,
    format_progress,
    key_commands,
    parse_remap,
    plan_routes,
)

EXIT_DAMAGED = 1  # replayed up to the damage of a truncated / corrupt bag


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``cw-safety replay``."""
    p.add_argument('bag', help='rosbag2 directory (sqlite3 or MCAP), or one .mcap / .db3 file')
    p.add_argument('-r', '--rate', type=float, default=1.0, help='speed factor (default 1.0)')
    p.add_argument('--fast', action='store_true',
                   help='as fast as possible, ignoring the recorded timing')
    p.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                   help='skip the first S seconds of the bag')
    p.add_argument('--duration', type=float, default=0.0, metavar='S',
                   help='play only S seconds of bag time (default: to the end)')
    p.add_argument('-l', '--loop', action='store_true', help='play again from the start')
    p.add_argument('--topics', nargs='+', default=[], metavar='TOPIC',
                   help='bag topics to play (default: all)')
    p.add_argument('--exclude', nargs='+', default=[], metavar='TOPIC',
                   help='bag topics not to play')
    p.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                   help='publish bag topic FROM as TO')
    p.add_argument('--no-clock', action='store_true', help='do not publish /clock')
    p.add_argument('--clock-rate', type=float, default=100.0, metavar='HZ',
                   help='/clock ticks per second between messages (default 100)')
    p.add_argument('--no-decode', action='store_true',
                   help='skip VelodyneScan topics instead of decoding them to points')
    p.add_argument('--points-topic', default=contract.TOPIC_POINTS,
                   help=f'topic of decoded VelodyneScan revolutions (default '
                        f'{contract.TOPIC_POINTS})')
    p.add_argument('--frame-id', default=contract.FRAME_SENSOR,
                   help=f'frame of decoded revolutions (default {contract.FRAME_SENSOR})')
    p.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                   help='before playing, wait up to S seconds until every topic has a '
                        'subscriber')
    p.add_argument('--delay', type=float, default=0.0, metavar='S',
                   help='sleep S seconds before playing')
    p.add_argument('--paused', action='store_true', help='start paused (interactive)')
    p.add_argument('--info', action='store_true', help='print the bag summary and exit')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress output')


def _config(args: argparse.Namespace) -> ReplayConfig:
    return ReplayConfig(
        rate=args.rate, fast=args.fast, start_offset_s=args.start_offset,
        duration_s=args.duration, loop=args.loop, topics=tuple(args.topics),
        exclude=tuple(args.exclude), remaps=tuple(parse_remap(r) for r in args.remap),
        clock=not args.no_clock, clock_rate_hz=args.clock_rate,
        decode_packets=not args.no_decode, points_topic=args.points_topic,
        frame_id=args.frame_id, start_paused=args.paused,
    )


# --- rclpy side -----------------------------------------------------------------------------
_TYPE_CACHE: dict[str, Any] = {}


def rclpy_type(msgtype: str) -> Any | None:
    """The rclpy message class of 'pkg/msg/Name', or None when not installed."""
    if msgtype in _TYPE_CACHE:
        return _TYPE_CACHE[msgtype]
    cls = None
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        try:
            cls = getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2], None)
        except ImportError:
            cls = None
    _TYPE_CACHE[msgtype] = cls
    return cls


def qos_profile(spec: QosSpec) -> Any:
    """Rclpy QoSProfile of a QosSpec."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                    else DurabilityPolicy.VOLATILE),
    )


class RclpySink:
    """Publishers of the routes, /clock, and the VelodyneScan decoders."""

    def __init__(self, node: Any, routes: dict[str, Route], cfg: ReplayConfig,
                 typestore: Any) -> None:
        from builtin_interfaces.msg import Time
        from ros_cw_safety.ros.qos import RELIABLE_QOS
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Header

        self._Clock, self._Time, self._Header = Clock, Time, Header
        self._cfg = cfg
        self._typestore = typestore
        from rclpy.duration import Duration

        self.publishers: dict[str, Any] = {}
        self._decoders: dict[str, Any] = {}
        self._reliable = [n for n, r in routes.items() if r.qos.reliable]
        self._ack_timeout = Duration(seconds=1.0)
        # As fast as possible, a reliable keep-last writer would overwrite samples a slow
        # reader has not acknowledged yet; waiting for the acks each half history (so at most
        # depth/2 samples are in flight) makes --fast lossless and still pipelined.
        self._ack_each = cfg.fast
        self._since_ack: dict[str, int] = {}
        self._ack_every = {n: max(1, r.qos.depth // 2) for n, r in routes.items()}
        for name, route in routes.items():
            self.publishers[name] = node.create_publisher(
                rclpy_type(route.msgtype), route.out_topic, qos_profile(route.qos))
        self._clock_pub = (node.create_publisher(Clock, '/clock', RELIABLE_QOS)
                           if cfg.clock else None)
        self._routes = routes
        self._decoder_totals: dict[str, tuple[int, int]] = {}

    def _decoder(self, topic: str) -> Any:
        dec = self._decoders.get(topic)
        if dec is None:
            from ros_cw_safety.bag.velodyne_scan import ScanToRevolutions

            dec = self._decoders[topic] = ScanToRevolutions(self._typestore)
        return dec

    def _publish_revolutions(self, topic: str, revs: list[Any]) -> int:
        from ros_cw_safety.ros.pointcloud2 import to_msg

        pub = self.publishers[topic]
        for rev in revs:
            if self._ack_each:
                self._pace(topic)
            stamp = int(rev.stamp_ns)
            header = self._Header(frame_id=self._cfg.frame_id,
                                  stamp=self._Time(sec=stamp // 1_000_000_000,
                                                   nanosec=stamp % 1_000_000_000))
            pub.publish(to_msg(rev.points, header))
        return len(revs)

    def publish(self, route: Route, bag_ns: int, data: bytes) -> int:
        """Publish CDR as is, or a VelodyneScan's finished revolutions as PointCloud2."""
        if route.kind == ROUTE_SCAN:
            return self._publish_revolutions(route.bag_topic,
                                             self._decoder(route.bag_topic).push(data))
        pub = self.publishers[route.bag_topic]
        if self._ack_each and route.qos.reliable:
            self._pace(route.bag_topic)
        pub.publish(data)
        return 1

    def _pace(self, topic: str) -> None:
        n = self._since_ack.get(topic, 0) + 1
        if n >= self._ack_every[topic]:
            self.publishers[topic].wait_for_all_acked(self._ack_timeout)
            n = 0
        self._since_ack[topic] = n

    def publish_clock(self, bag_ns: int) -> None:
        """Publish bag time on /clock."""
        if self._clock_pub is not None:
            self._clock_pub.publish(self._Clock(clock=self._Time(
                sec=bag_ns // 1_000_000_000, nanosec=bag_ns % 1_000_000_000)))

    def finish(self) -> int:
        """End of a pass: publish the decoders' last full revolutions."""
        n = sum(self._publish_revolutions(t, d.flush()) for t, d in self._decoders.items())
        for t, d in self._decoders.items():
            bad, tail = self._decoder_totals.get(t, (0, 0))
            self._decoder_totals[t] = (bad + d.bad_messages, tail + d.dropped_tail_points)
        self._decoders.clear()  # a loop pass starts a fresh assembly
        return n

    def drain(self, timeout_s: float = 3.0) -> bool:
        """Wait until reliable subscribers acknowledged everything (before the process ends)."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        ok = True
        for name in self._reliable:
            left = max(0.0, deadline - time.monotonic())
            ok = self.publishers[name].wait_for_all_acked(Duration(seconds=left)) and ok
        return ok

    def decoder_notes(self) -> list[str]:
        """What the VelodyneScan decoders skipped (bad messages, end-of-bag slivers)."""
        out = []
        for topic, (bad, tail) in sorted(self._decoder_totals.items()):
            if bad:
                out.append(f'{topic}: {bad} undecodable VelodyneScan messages skipped')
            if tail:
                out.append(f'{topic}: {tail} points after the last full revolution at the end '
                           f'of the bag not published')
        return out


MATCH_SETTLE_S = 0.25


def _wait_for_subscribers(sink: RclpySink, timeout_s: float) -> list[str]:
    """Wait until every publisher has a subscriber; return the topics still without one."""
    deadline = time.monotonic() + timeout_s
    while True:
        lonely = [p.topic_name for p in sink.publishers.values()
                  if p.get_subscription_count() == 0]
        if not lonely:
            # Our side of a match comes first; a best-effort sample sent before the subscriber
            # has matched us back is lost on its side. Discovery completes both within ms.
            time.sleep(MATCH_SETTLE_S)
            return lonely
        if time.monotonic() >= deadline:
            return lonely
        time.sleep(0.02)


class _Keyboard:
    """Reads keys from an interactive stdin (cbreak mode) into the player's command queue."""

    def __init__(self, on_command: Callable[[str], None]) -> None:
        import termios
        import tty

        self._fd = sys.stdin.fileno()
        self._old = termios.tcgetattr(self._fd)
        tty.setcbreak(self._fd)
        self._on_command = on_command
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._fd], [], [], 0.1)
            if ready:
                for cmd in key_commands(os.read(self._fd, 16).decode(errors='ignore')):
                    self._on_command(cmd)

    def close(self) -> None:
        import termios

        self._stop.set()
        self._thread.join(timeout=1.0)
        termios.tcsetattr(self._fd, termios.TCSADRAIN, self._old)


class _ProgressPrinter:
    """A live bar on a terminal; one line every few seconds into a log (bring-up)."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.period_s = 0.2 if self.tty else 5.0

    def __call__(self, p: ReplayProgress) -> None:
        if self.quiet:
            return
        line = format_progress(p)
        if self.tty:
            sys.stderr.write('\r\x1b[2K' + line)
            if p.state in ('done', 'stopped'):
                sys.stderr.write('\n')
        else:
            sys.stderr.write(line + '\n')
        sys.stderr.flush()


def run(args: argparse.Namespace) -> int:
    """Replay the bag; 0 when complete, 1 when it stopped at damage in the bag."""
    cfg = _config(args)
    with open_bag(args.bag) as bag:
        if args.info:
            print(bag.describe())
            return 0
        if bag.salvaged and not args.quiet:
            print(f'cw-safety replay: warning: {bag.path} is damaged, replaying what is '
                  f'readable ({bag.salvage_reason})', file=sys.stderr)
        return _play(bag, cfg, args)


def _play(bag: Bag, cfg: ReplayConfig, args: argparse.Namespace) -> int:
    import rclpy

    routes, skipped = plan_routes(bag, cfg, lambda t: rclpy_type(t) is not None)
    for topic, why in sorted(skipped.items()):
        print(f'cw-safety replay: warning: skipping {topic}: {why}', file=sys.stderr)
    if not routes:
        from ros_cw_safety.errors import ConfigError

        raise ConfigError(f'{bag.path}: nothing to replay (topics: '
                          f'{", ".join(sorted(bag.topics)) or "none"})')
    typestore = make_typestore(bag) if any(r.kind == ROUTE_SCAN for r in routes.values()) else None
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('replay', context=context,
                             start_parameter_services=False, enable_rosout=False)
    keyboard = None
    printer = _ProgressPrinter(args.quiet)
    old_handlers: dict[int, Any] = {}
    try:
        sink = RclpySink(node, routes, cfg, typestore)
        player = Player(bag, routes, sink, cfg, on_progress=printer,
                        progress_period_s=printer.period_s)

        def request_stop(signum: int, frame: object) -> None:
            player.stop()

        for sig in (signal.SIGINT, signal.SIGTERM):
            old_handlers[sig] = signal.signal(sig, request_stop)
        if not args.quiet:
            for r in routes.values():
                how = 'decoded to points' if r.kind == ROUTE_SCAN else 'cdr'
                rel = 'reliable' if r.qos.reliable else 'best_effort'
                print(f'cw-safety replay: {r.bag_topic} -> {r.out_topic} ({how}, {rel}, '
                      f'depth {r.qos.depth})', file=sys.stderr)
        if args.wait_for_subscribers > 0:
            lonely = _wait_for_subscribers(sink, args.wait_for_subscribers)
            if lonely and not args.quiet:
                print(f'cw-safety replay: no subscriber yet on {", ".join(lonely)}; playing',
                      file=sys.stderr)
        if args.delay > 0:
            time.sleep(args.delay)
        if sys.stdin.isatty() and not args.quiet:
            try:
                keyboard = _Keyboard(player.commands.put)
                print(f'cw-safety replay: {KEY_HELP}', file=sys.stderr)
            except Exception:  # noqa: BLE001 - no termios (not a real terminal): no keys
                keyboard = None
        progress = player.run()
        if not sink.drain() and not args.quiet:
            print('cw-safety replay: warning: not every reliable subscriber acknowledged the '
                  'last messages', file=sys.stderr)
        report = ReplayReport(progress, skipped)
        if not args.quiet:
            for line in report.lines():
                print(f'cw-safety replay: {line}', file=sys.stderr)
            for note in sink.decoder_notes():
                print(f'cw-safety replay: note: {note}', file=sys.stderr)
        if progress.damage:
            print(f'cw-safety replay: error: {progress.damage}; replayed up to the damage',
                  file=sys.stderr)
            return EXIT_DAMAGED
        return 0
    finally:
        if keyboard is not None:
            keyboard.close()
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
