"""
The replay core: which topics go where, with what QoS, at what time (pure: no rclpy).

:class:`Player` walks a :class:`~ros_cw_safety.bag.reader.Bag` and hands each message to a
:class:`ReplaySink` at its recorded time, scaled by the rate factor: start offset, duration,
loop, pause / step / rate change from a command queue (the keyboard when interactive), and
/clock ticks between messages so nodes on sim time see time advance smoothly. The rclpy sink
that publishes lives in :mod:`ros_cw_safety.bag.replay_command`; tests drive the player with a
fake sink and a fake clock.

Time: ``*_ns`` are bag times (the recorder's receive stamps, int ns); ``*_s`` wall seconds of
the injected monotonic clock.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping, Protocol, Sequence

from ros_cw_safety import contract
from ros_cw_safety.bag.reader import VELODYNE_SCAN, Bag
from ros_cw_safety.errors import ConfigError
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosReliability

ROUTE_RAW = 'raw'  # CDR bytes published as recorded
ROUTE_SCAN = 'scan'  # velodyne_msgs/VelodyneScan decoded to PointCloud2 revolutions

CMD_TOGGLE_PAUSE = 'toggle_pause'
CMD_STEP = 'step'
CMD_FASTER = 'faster'
CMD_SLOWER = 'slower'
CMD_QUIT = 'quit'

KEYS = {
    ' ': CMD_TOGGLE_PAUSE,
    'p': CMD_TOGGLE_PAUSE,
    's': CMD_STEP,
    '.': CMD_STEP,
    '\x1b[C': CMD_STEP,  # right arrow
    '+': CMD_FASTER,
    '\x1b[A': CMD_FASTER,  # up arrow
    '-': CMD_SLOWER,
    '\x1b[B': CMD_SLOWER,  # down arrow
    'q': CMD_QUIT,
}
KEY_HELP = 'space: pause/resume  s or ->: step  + / -: rate  q: quit'
RATE_STEP = 1.25


# --- configuration ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReplayConfig:
    """What to replay and how (mirrors the ``cw-safety replay`` options)."""

    rate: float = 1.0  # playback speed factor
    fast: bool = False  # as fast as possible, ignoring recorded timing
    start_offset_s: float = 0.0  # skip this much of the bag's beginning
    duration_s: float = 0.0  # play only this much bag time (0 = to the end)
    loop: bool = False
    topics: tuple[str, ...] = ()  # bag topics to play (empty = all)
    exclude: tuple[str, ...] = ()
    remaps: tuple[tuple[str, str], ...] = ()  # (bag topic, published topic)
    clock: bool = True  # publish /clock
    clock_rate_hz: float = 100.0  # /clock ticks between messages
    decode_packets: bool = True  # VelodyneScan -> PointCloud2 through the driver's core
    points_topic: str = contract.TOPIC_POINTS
    frame_id: str = contract.FRAME_SENSOR
    start_paused: bool = False

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise ConfigError(f'replay.rate: must be > 0, got {self.rate}')
        if self.start_offset_s < 0:
            raise ConfigError(f'replay.start_offset_s: must be >= 0, got {self.start_offset_s}')
        if self.duration_s < 0:
            raise ConfigError(f'replay.duration_s: must be >= 0, got {self.duration_s}')
        if not self.clock_rate_hz > 0:
            raise ConfigError(f'replay.clock_rate_hz: must be > 0, got {self.clock_rate_hz}')


def parse_remap(text: str) -> tuple[str, str]:
    """``FROM:=TO`` (ros2 bag play's syntax) -> (absolute FROM, absolute TO)."""
    src, sep, dst = text.partition(':=')
    if not sep or not src.strip() or not dst.strip():
        raise ConfigError(f'replay.remap: expected FROM:=TO, got {text!r}')
    return absolute(src.strip()), absolute(dst.strip())


def absolute(topic: str) -> str:
    """Topic name with one leading slash (bags store absolute names)."""
    return '/' + topic.strip().lstrip('/')


# --- routing ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class QosSpec:
    """The QoS a replay publisher offers (converted to rclpy's QoSProfile by the sink)."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = 10


def qos_from_offers(offers: Sequence[Qos]) -> QosSpec:
    """
    The publisher QoS that reproduces what the recorded publishers offered.

    As rosbag2's player: reliable only when every recorded publisher was reliable (a reliable
    offer would otherwise match subscribers the original never served, and vice versa),
    transient-local only when all were; depth the largest keep-last depth. No recorded
    profile (old bags, other drivers): reliable, volatile, depth 10, which every subscriber
    matches.
    """
    known = [q for q in offers if q.reliability in (QosReliability.RELIABLE,
                                                    QosReliability.BEST_EFFORT)]
    if not known:
        return QosSpec()
    reliable = all(q.reliability == QosReliability.RELIABLE for q in known)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in known)
    depths = [q.depth for q in known if q.history == QosHistory.KEEP_LAST and q.depth > 0]
    return QosSpec(reliable, latched, max(depths, default=10))


@dataclass(frozen=True)
class Route:
    """Where one bag topic goes."""

    bag_topic: str
    kind: str  # ROUTE_RAW | ROUTE_SCAN
    out_topic: str
    msgtype: str  # the published type
    qos: QosSpec


def plan_routes(
    bag: Bag,
    cfg: ReplayConfig,
    known_type: Callable[[str], bool],
) -> tuple[dict[str, Route], dict[str, str]]:
    """
    Routes of the selected topics and the reasons others are skipped.

    ``known_type(msgtype)`` says whether the publishing side can publish that type (rclpy has
    its Python class); VelodyneScan goes through the decoder instead (rclpy has no
    velodyne_msgs in the PyPI wheel set, and the graph consumes points).
    """
    include = {absolute(t) for t in cfg.topics}
    exclude = {absolute(t) for t in cfg.exclude}
    missing = include - set(bag.topics)
    if missing:
        have = ', '.join(sorted(bag.topics)) or 'none'
        raise ConfigError(f'replay.topics: {", ".join(sorted(missing))} not in the bag '
                          f'(it has: {have})')
    remaps = dict(cfg.remaps)
    routes: dict[str, Route] = {}
    skipped: dict[str, str] = {}
    for name, topic in sorted(bag.topics.items()):
        if (include and name not in include) or name in exclude:
            continue
        if topic.msgtype == VELODYNE_SCAN and cfg.decode_packets:
            out = remaps.get(name, absolute(cfg.points_topic))
            routes[name] = Route(name, ROUTE_SCAN, out, 'sensor_msgs/msg/PointCloud2',
                                 QosSpec(reliable=True, depth=10))
        elif known_type(topic.msgtype):
            routes[name] = Route(name, ROUTE_RAW, remaps.get(name, name), topic.msgtype,
                                 qos_from_offers(topic.offered_qos))
        else:
            skipped[name] = f'type {topic.msgtype} unknown to rclpy'
    outs: dict[str, str] = {}
    for r in routes.values():
        if r.out_topic in outs:
            raise ConfigError(f'replay: {outs[r.out_topic]} and {r.bag_topic} would both '
                              f'publish {r.out_topic}; exclude or remap one')
        outs[r.out_topic] = r.bag_topic
    return routes, skipped


# --- time ---------------------------------------------------------------------------------------
class PlaybackClock:
    """
    Maps bag time to wall time for a rate factor, with pause and re-anchoring.

    ``wall_at(bag_ns)`` is when a message is due; ``bag_at(wall_s)`` is the bag time to
    publish on /clock now (frozen while paused).
    """

    def __init__(self, rate: float = 1.0) -> None:
        self.rate = rate
        self.paused = False
        self._bag0 = 0
        self._wall0 = 0.0
        self._paused_at_ns = 0

    def anchor(self, bag_ns: int, wall_s: float) -> None:
        """Bag time ``bag_ns`` plays at wall time ``wall_s``."""
        self._bag0 = int(bag_ns)
        self._wall0 = float(wall_s)
        self._paused_at_ns = int(bag_ns)

    def wall_at(self, bag_ns: int) -> float:
        """Wall time at which bag time ``bag_ns`` is due (inf while paused)."""
        if self.paused:
            return float('inf')
        return self._wall0 + (bag_ns - self._bag0) * 1e-9 / self.rate

    def bag_at(self, wall_s: float) -> int:
        """Bag time now."""
        if self.paused:
            return self._paused_at_ns
        return self._bag0 + int(round((wall_s - self._wall0) * self.rate * 1e9))

    def pause(self, wall_s: float) -> None:
        """Freeze bag time."""
        if not self.paused:
            self._paused_at_ns = self.bag_at(wall_s)
            self.paused = True

    def resume(self, wall_s: float) -> None:
        """Continue from where bag time froze."""
        if self.paused:
            self.paused = False
            self.anchor(self._paused_at_ns, wall_s)

    def set_rate(self, rate: float, wall_s: float) -> None:
        """Change speed without a jump in bag time."""
        now_ns = self.bag_at(wall_s)
        self.rate = rate
        if self.paused:
            self._paused_at_ns = now_ns
        else:
            self.anchor(now_ns, wall_s)

    def stepped_to(self, bag_ns: int) -> None:
        """While paused, bag time moves to a stepped message."""
        self._paused_at_ns = max(self._paused_at_ns, int(bag_ns))


# --- the player ---------------------------------------------------------------------------------
class ReplaySink(Protocol):
    """Receives what the player plays (rclpy publishers in the command)."""

    def publish(self, route: Route, bag_ns: int, data: bytes) -> int:
        """Publish one recorded message; return how many messages went out (decoders)."""

    def publish_clock(self, bag_ns: int) -> None:
        """Publish /clock."""

    def finish(self) -> int:
        """End of the bag: flush decoders; return how many messages went out."""


@dataclass
class ReplayProgress:
    """What the progress line shows."""

    state: str = 'playing'  # playing | paused | fast | done | stopped
    bag_ns: int = 0
    start_ns: int = 0
    duration_ns: int = 0
    wall_s: float = 0.0  # since playback started (pauses included)
    played: int = 0  # bag messages played
    published: int = 0  # messages published (decoded revolutions count once each)
    rate: float = 1.0
    loop_pass: int = 0
    damage: str | None = None
    played_ns: int = 0  # bag time played (for the actual rate), pauses excluded
    playing_wall_s: float = 0.0

    @property
    def actual_rate(self) -> float:
        """Bag seconds played per wall second while playing."""
        return self.played_ns * 1e-9 / self.playing_wall_s if self.playing_wall_s > 0 else 0.0


def format_progress(p: ReplayProgress, width: int = 24) -> str:
    """One status line: state, bar, bag time, rate, counts."""
    frac = 0.0
    if p.duration_ns > 0:
        frac = min(1.0, max(0.0, (p.bag_ns - p.start_ns) / p.duration_ns))
    fill = int(round(frac * width))
    bar = '#' * fill + '-' * (width - fill)
    t = (p.bag_ns - p.start_ns) * 1e-9
    total = p.duration_ns * 1e-9
    rate = 'max' if p.state == 'fast' else f'x{p.rate:.2f}'
    loop = f' pass {p.loop_pass + 1}' if p.loop_pass else ''
    return (f'[{p.state.upper():7s}] [{bar}] {t:8.3f}/{total:.3f} s  bag {p.bag_ns * 1e-9:.3f}  '
            f'rate {rate} (actual x{p.actual_rate:.2f})  msgs {p.played}  out {p.published}'
            f'{loop}')


class Player:
    """
    Plays a bag's routed topics into a sink with the recorded timing.

    ``commands`` (CMD_* strings) steer playback while it runs; ``stop()`` ends it from any
    thread. ``now`` and ``sleep`` are injectable so the timing is tested without waiting.
    """

    def __init__(
        self,
        bag: Bag,
        routes: Mapping[str, Route],
        sink: ReplaySink,
        cfg: ReplayConfig,
        *,
        now: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        on_progress: Callable[[ReplayProgress], None] | None = None,
        progress_period_s: float = 0.2,
    ) -> None:
        self.bag = bag
        self.routes = dict(routes)
        self.sink = sink
        self.cfg = cfg
        self.commands: queue.Queue[str] = queue.Queue()
        self.progress = ReplayProgress(rate=cfg.rate)
        self._now = now
        self._sleep = sleep
        self._on_progress = on_progress
        self._progress_period_s = progress_period_s
        self._stop = threading.Event()
        self.clock = PlaybackClock(cfg.rate)
        self._step_pending = False
        self._next_progress_s = 0.0
        self._next_clock_s = 0.0
        self._last_clock_ns: int | None = None
        self._t_start = 0.0
        self._play_since: float | None = None
        self.start_ns = bag.start_ns + int(round(cfg.start_offset_s * 1e9))
        self.stop_ns = (self.start_ns + int(round(cfg.duration_s * 1e9))
                        if cfg.duration_s > 0 else None)

    def stop(self) -> None:
        """End playback at the next opportunity (thread-safe)."""
        self._stop.set()

    @property
    def stopped(self) -> bool:
        """True once stop() was called or 'quit' was received."""
        return self._stop.is_set()

    # -- the loop --------------------------------------------------------------------------
    def run(self) -> ReplayProgress:
        """Play until the end (or forever with loop) or stop(); return the final progress."""
        p = self.progress
        end_ns = self.bag.end_ns if self.stop_ns is None else min(self.bag.end_ns,
                                                                  self.stop_ns - 1)
        p.start_ns = self.start_ns
        p.duration_ns = max(0, end_ns - self.start_ns)
        p.bag_ns = self.start_ns
        self._t_start = self._now()
        if self.cfg.start_paused:
            self.clock.pause(self._t_start)
        topics = list(self.routes)
        while not self.stopped:
            self._begin_pass()
            for topic, bag_ns, data in self.bag.messages(topics, self.start_ns, self.stop_ns):
                if not self._wait_until(bag_ns):
                    break
                route = self.routes[topic]
                self._publish_clock(bag_ns)
                p.published += self.sink.publish(route, bag_ns, data)
                p.played += 1
                p.played_ns += max(0, bag_ns - p.bag_ns)
                p.bag_ns = bag_ns
                self._tick_progress()
            p.published += self.sink.finish()
            if self.bag.damage:
                p.damage = self.bag.damage
                break
            if not self.cfg.loop or self.stopped:
                break
            p.loop_pass += 1
        p.state = 'stopped' if self.stopped else 'done'
        p.rate = self.clock.rate
        self._account_playing()
        p.wall_s = self._now() - self._t_start
        if self._on_progress is not None:
            self._on_progress(p)
        return p

    def _begin_pass(self) -> None:
        now = self._now()
        paused = self.clock.paused
        self.clock.paused = False
        self.clock.anchor(self.start_ns, now)
        if paused:
            self.clock.pause(now)
        self.progress.bag_ns = self.start_ns
        self._last_clock_ns = None
        self._publish_clock(self.start_ns)
        self._play_since = None if paused else now

    def _publish_clock(self, bag_ns: int) -> None:
        if not self.cfg.clock:
            return
        if self._last_clock_ns is not None and bag_ns <= self._last_clock_ns:
            return  # /clock never runs backwards within a pass
        self._last_clock_ns = bag_ns
        self.sink.publish_clock(bag_ns)

    def _account_playing(self) -> None:
        if self._play_since is not None:
            now = self._now()
            self.progress.playing_wall_s += now - self._play_since
            self._play_since = now

    def _tick_progress(self, force: bool = False) -> None:
        now = self._now()
        self._account_playing()
        if self._on_progress is None or (not force and now < self._next_progress_s):
            return
        self._next_progress_s = now + self._progress_period_s
        p = self.progress
        p.wall_s = now - self._t_start
        p.rate = self.clock.rate
        p.state = 'paused' if self.clock.paused else ('fast' if self.cfg.fast else 'playing')
        self._on_progress(p)

    def _handle_commands(self) -> None:
        while True:
            try:
                cmd = self.commands.get_nowait()
            except queue.Empty:
                return
            now = self._now()
            if cmd == CMD_TOGGLE_PAUSE:
                if self.clock.paused:
                    self.clock.resume(now)
                    self._play_since = now
                else:
                    self._account_playing()
                    self._play_since = None
                    self.clock.pause(now)
            elif cmd == CMD_STEP:
                if not self.clock.paused:
                    self._account_playing()
                    self._play_since = None
                    self.clock.pause(now)
                self._step_pending = True
            elif cmd == CMD_FASTER:
                self.clock.set_rate(self.clock.rate * RATE_STEP, now)
            elif cmd == CMD_SLOWER:
                self.clock.set_rate(self.clock.rate / RATE_STEP, now)
            elif cmd == CMD_QUIT:
                self.stop()
            self._tick_progress(force=True)

    def _wait_until(self, bag_ns: int) -> bool:
        """Wait until ``bag_ns`` is due; False when stopped meanwhile."""
        period = 1.0 / self.cfg.clock_rate_hz
        while True:
            self._handle_commands()
            if self.stopped:
                return False
            if self.clock.paused:
                if self._step_pending:
                    self._step_pending = False
                    self.clock.stepped_to(bag_ns)
                    return True
                self._tick_progress()
                self._sleep(min(0.05, period))
                continue
            if self.cfg.fast:
                return True
            now = self._now()
            due = self.clock.wall_at(bag_ns)
            if now >= due:
                return True
            if now >= self._next_clock_s:
                self._next_clock_s = now + period
                self._publish_clock(min(bag_ns - 1, self.clock.bag_at(now)))
                self._tick_progress()
            self._sleep(max(0.0, min(due - now, self._next_clock_s - now, 0.05)))


def key_commands(chars: Iterable[str]) -> list[str]:
    """Commands in a burst of keyboard input (arrow keys are 3-character escapes)."""
    text = ''.join(chars)
    out = []
    i = 0
    while i < len(text):
        if text.startswith('\x1b[', i) and i + 2 < len(text):
            key = text[i:i + 3]
            i += 3
        else:
            key = text[i].lower() if text[i] not in '+-.' else text[i]
            i += 1
        if key in KEYS:
            out.append(KEYS[key])
    return out


@dataclass
class ReplayReport:
    """Final summary of a replay (printed by the command)."""

    progress: ReplayProgress
    skipped: dict[str, str] = field(default_factory=dict)

    def lines(self) -> list[str]:
        """Summary lines."""
        p = self.progress
        out = [f'replayed {p.played} messages ({p.published} published) of '
               f'{p.duration_ns * 1e-9:.3f} s bag time in {p.wall_s:.3f} s '
               f'(x{p.actual_rate:.2f} real time)'
               + (f', {p.loop_pass + 1} passes' if p.loop_pass else '')]
        for topic, why in sorted(self.skipped.items()):
            out.append(f'skipped {topic}: {why}')
        return out
