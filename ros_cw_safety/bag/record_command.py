"""
``cw-safety record``: record graph topics to a rosbag2 MCAP bag (the thin rclpy side).

Topics are subscribed raw (CDR bytes, no deserialization) as soon as a publisher appears, with
a QoS that matches every publisher; the offered QoS profiles go into the bag so a replay
offers the same. Messages lost in the middleware (message_lost events) or in the write queue
are counted, reported on /diagnostics while recording and in the final summary; the exit code
is 1 when anything was lost.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from datetime import datetime
from typing import Any

from ros_cw_safety.bag.record import (
    DEFAULT_TOPICS,
    RecordingSession,
    RecordingSummary,
    subscription_qos,
    wanted_topic,
)
from ros_cw_safety.bag.replay_command import qos_profile, rclpy_type
from ros_cw_safety.bag.writer import BagWriter, SplitPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

EXIT_LOST = 1  # recorded, but messages were lost (see the summary)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``cw-safety record``."""
    p.add_argument('--topics', nargs='+', default=list(DEFAULT_TOPICS), metavar='TOPIC',
                   help='topics to record (default: the graph\'s inputs, odometry, tracks, '
                        'identities, alerts, zones, activities, sim truth)')
    p.add_argument('-a', '--all', action='store_true',
                   help='record every topic in the graph (except /rosout, /parameter_events)')
    p.add_argument('--exclude', nargs='+', default=[], metavar='TOPIC',
                   help='topics not to record')
    p.add_argument('-o', '--out', default=None,
                   help='bag directory to create (default: cw_safety_YYYYmmdd_HHMMSS)')
    p.add_argument('-b', '--max-bag-size', type=int, default=0, metavar='BYTES',
                   help='start a new file when the current one reaches this size (0: never)')
    p.add_argument('-d', '--max-bag-duration', type=float, default=0.0, metavar='S',
                   help='start a new file after this much bag time (0: never)')
    p.add_argument('--compression', choices=('none', 'zstd'), default='none',
                   help='MCAP chunk compression (default none)')
    p.add_argument('--duration', type=float, default=0.0, metavar='S',
                   help='stop after S seconds (default: until Ctrl-C / SIGTERM)')
    p.add_argument('--max-cache-mb', type=float, default=256.0,
                   help='memory for messages waiting for the disk (default 256 MiB)')
    p.add_argument('--use-sim-time', action='store_true',
                   help='stamp messages with /clock time instead of the host clock')
    p.add_argument('-q', '--quiet', action='store_true', help='only the final summary')


def offered_qos(infos: list[Any]) -> list[Qos]:
    """Rosbags Qos of the publishers' endpoint infos (rclpy and rmw share enum values)."""
    out = []
    for info in infos:
        q = info.qos_profile

        def t(d: Any) -> QosTime:
            ns = int(d.nanoseconds)
            return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

        def enum(cls: Any, value: Any) -> Any:
            try:
                return cls(int(value))
            except ValueError:
                return cls.UNKNOWN

        out.append(Qos(
            enum(QosHistory, q.history), int(q.depth), enum(QosReliability, q.reliability),
            enum(QosDurability, q.durability), t(q.deadline), t(q.lifespan),
            enum(QosLiveliness, q.liveliness), t(q.liveliness_lease_duration),
            bool(q.avoid_ros_namespace_conventions),
        ))
    return out


class Recorder:
    """The rclpy node side: discovers topics, subscribes raw, feeds the session."""

    def __init__(self, node: Any, session: RecordingSession, args: argparse.Namespace) -> None:
        from rclpy.event_handler import SubscriptionEventCallbacks
        from ros_cw_safety.ros.diagnostics import OK, WARN, HealthReporter

        self._events = SubscriptionEventCallbacks
        self.node = node
        self.session = session
        self.args = args
        self.subscriptions: dict[str, Any] = {}
        self._refused: set[str] = set()
        self._ok, self._warn = OK, WARN
        self._health = HealthReporter(node, 'recorder')
        self._health.on_publish(self._report)

    def _report(self) -> tuple[int, str, dict]:
        counters = self.session.counters
        lost = sum(c.lost for c in counters)
        values = {'topics': len(counters), 'written': sum(c.written for c in counters),
                  'lost': lost, 'queued_bytes': self.session.queued_bytes,
                  'files': len(self.session.writer.files)}
        for c in counters:
            values[f'{c.topic}/written'] = c.written
            values[f'{c.topic}/lost'] = c.lost
        if lost:
            return self._warn, f'recording, {lost} messages lost', values
        return self._ok, f'recording {len(counters)} topics', values

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher now."""
        for name, types in self.node.get_topic_names_and_types():
            if name in self.subscriptions or name in self._refused:
                continue
            if not wanted_topic(name, self.args.topics, self.args.all, self.args.exclude):
                continue
            msgtype = types[0]
            cls = rclpy_type(msgtype)
            if cls is None or len(types) > 1:
                self._refused.add(name)
                why = (f'several types {types}' if len(types) > 1
                       else f'type {msgtype} unknown to rclpy')
                print(f'cw-safety record: warning: not recording {name}: {why}',
                      file=sys.stderr)
                continue
            pubs = self.node.get_publishers_info_by_topic(name)
            offers = offered_qos(pubs)
            try:
                handle = self.session.add_topic(name, msgtype, offers)
            except Exception as err:  # noqa: BLE001 - e.g. no definition: skip, say so
                self._refused.add(name)
                print(f'cw-safety record: warning: not recording {name}: {err}',
                      file=sys.stderr)
                continue
            spec = subscription_qos(offers)
            self.subscriptions[name] = self.node.create_subscription(
                cls, name, self._callback(handle), qos_profile(spec), raw=True,
                event_callbacks=self._events(message_lost=self._lost_callback(handle)),
            )
            if not self.args.quiet:
                rel = 'reliable' if spec.reliable else 'best_effort'
                dur = ', transient_local' if spec.transient_local else ''
                print(f'cw-safety record: recording {name} [{msgtype}] ({rel}{dur})',
                      file=sys.stderr)

    def _callback(self, handle: int) -> Any:
        clock = self.node.get_clock()
        offer = self.session.offer

        def cb(data: bytes) -> None:
            offer(handle, clock.now().nanoseconds, data)

        return cb

    def _lost_callback(self, handle: int) -> Any:
        def cb(info: Any) -> None:
            self.session.note_lost(handle, info.total_count_change)

        return cb


def run(args: argparse.Namespace) -> int:
    """Record until Ctrl-C / SIGTERM or --duration; 0, or 1 when messages were lost."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    out = args.out or datetime.now().strftime('cw_safety_%Y%m%d_%H%M%S')
    writer = BagWriter(out, split=SplitPolicy(args.max_bag_size, args.max_bag_duration),
                       compression=args.compression,
                       custom_data={'recorded_by': 'cw-safety record'})
    session = RecordingSession(writer, max_queue_bytes=int(args.max_cache_mb * 2**20))
    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = [Parameter('use_sim_time', value=True)] if args.use_sim_time else []
    node = rclpy.create_node('recorder', context=context, parameter_overrides=overrides)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()

    def request_stop(signum: int, frame: object) -> None:
        stop.set()

    old = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    summary: RecordingSummary | None = None
    try:
        recorder = Recorder(node, session, args)
        if not args.quiet:
            print(f'cw-safety record: writing {writer.path}', file=sys.stderr)
        t_end = time.monotonic() + args.duration if args.duration > 0 else None
        next_discovery = 0.0
        while not stop.is_set():
            now = time.monotonic()
            if t_end is not None and now >= t_end:
                break
            if now >= next_discovery:
                recorder.discover()
                next_discovery = now + 0.25
            executor.spin_once(timeout_sec=0.05)
        # Take what already arrived before closing the subscriptions.
        deadline = time.monotonic() + 0.2
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        summary = session.close()
    for line in summary.lines():
        print(f'cw-safety record: {line}', file=sys.stderr)
    if session.error is not None:
        print(f'cw-safety record: error: writing failed: {session.error}', file=sys.stderr)
    if summary.lost:
        print(f'cw-safety record: error: {summary.lost} messages lost (see above)',
              file=sys.stderr)
        return EXIT_LOST
    return 0
