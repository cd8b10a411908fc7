"""The replay core without ROS: timing, window, loop, pause/step, routing, QoS, /clock."""

from __future__ import annotations

from pathlib import Path

import pytest
from ros_cw_safety.bag.reader import make_typestore, open_bag
from ros_cw_safety.bag.replay import (
    CMD_FASTER,
    CMD_QUIT,
    CMD_STEP,
    CMD_TOGGLE_PAUSE,
    ROUTE_RAW,
    ROUTE_SCAN,
    PlaybackClock,
    Player,
    ReplayConfig,
    format_progress,
    key_commands,
    parse_remap,
    plan_routes,
    qos_from_offers,
)
from ros_cw_safety.bag.writer import BagWriter
from ros_cw_safety.errors import ConfigError
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

T0 = 5_000_000_000
STEP_NS = 100_000_000


class FakeTime:
    """A monotonic clock that advances only when the player sleeps."""

    def __init__(self) -> None:
        self.t = 1000.0
        self.hooks: list = []  # (time, fn) run once when time passes them

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += max(dt, 1e-4)
        for item in list(self.hooks):
            if self.t >= item[0]:
                self.hooks.remove(item)
                item[1]()


class Sink:
    """Records what the player publishes, with the fake wall time."""

    def __init__(self, ft: FakeTime) -> None:
        self.ft = ft
        self.published: list[tuple[float, str, int, bytes]] = []
        self.clock: list[int] = []

    def publish(self, route, bag_ns, data) -> int:
        self.published.append((self.ft.t, route.out_topic, bag_ns, data))
        return 1

    def publish_clock(self, bag_ns) -> None:
        self.clock.append(bag_ns)

    def finish(self) -> int:
        return 0


def _qos(rel: QosReliability, dur: QosDurability = QosDurability.VOLATILE, depth: int = 5) -> Qos:
    z = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, rel, dur, z, z, QosLiveliness.AUTOMATIC, z, False)


@pytest.fixture
def string_bag(tmp_path: Path) -> Path:
    """/a at 0, 100, ... 900 ms; /b at 50, 250, 450 ms (std_msgs/String)."""
    store = make_typestore()
    w = BagWriter(tmp_path / 'strings', typestore=store)
    a = w.add_topic('/a', 'std_msgs/msg/String')
    b = w.add_topic('/b', 'std_msgs/msg/String', offered_qos=[_qos(QosReliability.BEST_EFFORT)])
    msgs = [(T0 + i * STEP_NS, a, f'a{i}') for i in range(10)]
    msgs += [(T0 + 50_000_000 + i * 2 * STEP_NS, b, f'b{i}') for i in range(3)]
    for stamp, h, text in sorted(msgs):
        w.write(h, stamp, store.serialize_cdr(store.types['std_msgs/msg/String'](data=text),
                                              'std_msgs/msg/String'))
    w.close()
    return tmp_path / 'strings'


def _play(bag_path: Path, cfg: ReplayConfig, hooks=()) -> tuple[Sink, FakeTime, object]:
    ft = FakeTime()
    ft.hooks = list(hooks)
    sink = Sink(ft)
    with open_bag(bag_path) as bag:
        routes, _ = plan_routes(bag, cfg, lambda t: True)
        player = Player(bag, routes, sink, cfg, now=ft.now, sleep=ft.sleep)
        ft.hooks = [(t, (lambda f=fn, p=player: f(p))) for t, fn in hooks]
        progress = player.run()
    return sink, ft, progress


def test_messages_go_out_at_their_recorded_times(string_bag):
    sink, ft, progress = _play(string_bag, ReplayConfig())
    assert len(sink.published) == 13
    t_first = sink.published[0][0]
    for wall, _, bag_ns, _ in sink.published:
        assert wall - t_first == pytest.approx((bag_ns - T0) * 1e-9, abs=2e-3)
    assert progress.state == 'done'


def test_rate_factor_scales_the_wall_time(string_bag):
    sink, _, _ = _play(string_bag, ReplayConfig(rate=4.0))
    span = sink.published[-1][0] - sink.published[0][0]
    assert span == pytest.approx(0.9 / 4.0, abs=2e-3)


def test_fast_mode_does_not_wait(string_bag):
    sink, _, _ = _play(string_bag, ReplayConfig(fast=True))
    assert sink.published[-1][0] - sink.published[0][0] < 1e-6


def test_start_offset_and_duration_select_a_window(string_bag):
    sink, _, _ = _play(string_bag, ReplayConfig(start_offset_s=0.2, duration_s=0.3))
    stamps = [p[2] for p in sink.published]
    assert stamps[0] == T0 + 2 * STEP_NS
    assert all(T0 + 2 * STEP_NS <= s < T0 + 5 * STEP_NS for s in stamps)
    assert len(stamps) == 5  # a2, b1, a3, a4, b2


def test_loop_plays_the_bag_again_from_the_start(string_bag):
    hooks = [(1002.5, lambda p: p.stop())]
    sink, _, progress = _play(string_bag, ReplayConfig(loop=True), hooks)
    assert progress.loop_pass >= 1
    firsts = [i for i, p in enumerate(sink.published) if p[2] == T0]
    assert len(firsts) >= 2


def test_topic_selection_exclusion_and_remap(string_bag):
    with open_bag(string_bag) as bag:
        routes, _ = plan_routes(bag, ReplayConfig(topics=('a',)), lambda t: True)
        assert list(routes) == ['/a']
        routes, _ = plan_routes(bag, ReplayConfig(exclude=('/a',)), lambda t: True)
        assert list(routes) == ['/b']
        routes, _ = plan_routes(bag, ReplayConfig(remaps=(parse_remap('b:=/x/y'),)),
                                lambda t: True)
        assert routes['/b'].out_topic == '/x/y' and routes['/a'].out_topic == '/a'
        with pytest.raises(ConfigError, match='/nope not in the bag'):
            plan_routes(bag, ReplayConfig(topics=('/nope',)), lambda t: True)
        with pytest.raises(ConfigError, match='would both publish /a'):
            plan_routes(bag, ReplayConfig(remaps=(('/b', '/a'),)), lambda t: True)


def test_types_unknown_to_rclpy_are_skipped_with_a_reason(string_bag):
    with open_bag(string_bag) as bag:
        routes, skipped = plan_routes(bag, ReplayConfig(), lambda t: False)
    assert routes == {} and 'unknown to rclpy' in skipped['/a']


def test_velodyne_scan_topics_route_through_the_decoder_to_points(shared_data):
    with open_bag(shared_data / 'vlp16_dual_nebula') as bag:
        routes, _ = plan_routes(bag, ReplayConfig(), lambda t: False)
        assert routes['/velodyne_packets'].kind == ROUTE_SCAN
        assert routes['/velodyne_packets'].out_topic == '/velodyne_points'
        routes, skipped = plan_routes(bag, ReplayConfig(decode_packets=False), lambda t: False)
        assert not routes and '/velodyne_packets' in skipped


def test_recorded_qos_offers_are_reproduced():
    assert qos_from_offers([]).reliable  # unknown: reliable matches every subscriber
    be = qos_from_offers([_qos(QosReliability.BEST_EFFORT, depth=5)])
    assert not be.reliable and be.depth == 5
    mixed = qos_from_offers([_qos(QosReliability.RELIABLE), _qos(QosReliability.BEST_EFFORT)])
    assert not mixed.reliable
    latched = qos_from_offers([_qos(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 1)])
    assert latched.reliable and latched.transient_local and latched.depth == 1


def test_raw_routes_keep_the_bag_qos(string_bag):
    with open_bag(string_bag) as bag:
        routes, _ = plan_routes(bag, ReplayConfig(), lambda t: True)
    assert routes['/a'].kind == ROUTE_RAW and routes['/a'].qos.reliable
    assert not routes['/b'].qos.reliable


def test_pause_freezes_time_and_step_publishes_one_message(string_bag):
    hooks = [
        (1000.25, lambda p: p.commands.put(CMD_TOGGLE_PAUSE)),
        (1001.25, lambda p: p.commands.put(CMD_STEP)),
        (1002.0, lambda p: p.commands.put(CMD_TOGGLE_PAUSE)),
    ]
    sink, _, _ = _play(string_bag, ReplayConfig(), hooks)
    walls = [p[0] for p in sink.published]
    stamps = [p[2] for p in sink.published]
    before = [s for w, s in zip(walls, stamps, strict=False) if w < 1000.26]
    during = [s for w, s in zip(walls, stamps, strict=False) if 1000.26 <= w < 1002.0]
    assert len(during) == 1 and during[0] == sorted(stamps)[len(before)]  # the stepped one
    assert len(sink.published) == 13
    # After resuming, the rest keeps its recorded spacing.
    after = [(w, s) for w, s in zip(walls, stamps, strict=False) if w >= 1002.0]
    assert after[-1][0] - after[0][0] == pytest.approx((after[-1][1] - after[0][1]) * 1e-9,
                                                       abs=2e-3)


def test_quit_and_rate_commands(string_bag):
    hooks = [(1000.1, lambda p: p.commands.put(CMD_FASTER)),
             (1000.3, lambda p: p.commands.put(CMD_QUIT))]
    sink, _, progress = _play(string_bag, ReplayConfig(), hooks)
    assert progress.state == 'stopped' and len(sink.published) < 13
    assert progress.rate > 1.0


def test_clock_never_runs_backwards_and_ticks_between_messages(string_bag):
    sink, _, _ = _play(string_bag, ReplayConfig(clock_rate_hz=50.0))
    assert sink.clock == sorted(sink.clock)
    assert len(sink.clock) > 13 * 2  # ticks between the 13 messages (0.9 s at 50 Hz)
    assert sink.clock[0] == T0 and sink.clock[-1] <= T0 + 9 * STEP_NS


def test_playback_clock_pause_resume_and_rate_change():
    c = PlaybackClock(rate=2.0)
    c.anchor(1_000, 10.0)
    assert c.wall_at(1_000 + 2_000_000_000) == pytest.approx(11.0)
    c.pause(10.5)
    assert c.bag_at(20.0) == 1_000 + 1_000_000_000
    c.resume(20.0)
    assert c.wall_at(1_000 + 2_000_000_000) == pytest.approx(20.5)
    c.set_rate(1.0, 20.5)
    assert c.wall_at(1_000 + 3_000_000_000) == pytest.approx(21.5)


def test_keys_map_to_commands():
    assert key_commands(' s+-q') == [CMD_TOGGLE_PAUSE, CMD_STEP, CMD_FASTER, 'slower', CMD_QUIT]
    assert key_commands('\x1b[C') == [CMD_STEP]


def test_bad_options_are_config_errors():
    with pytest.raises(ConfigError, match='replay.rate'):
        ReplayConfig(rate=0.0)
    with pytest.raises(ConfigError, match='FROM:=TO'):
        parse_remap('a=b')


def test_progress_line_shows_time_and_rate(string_bag):
    lines = []
    ft = FakeTime()
    with open_bag(string_bag) as bag:
        routes, _ = plan_routes(bag, ReplayConfig(), lambda t: True)
        Player(bag, routes, Sink(ft), ReplayConfig(), now=ft.now, sleep=ft.sleep,
               on_progress=lambda p: lines.append(format_progress(p))).run()
    assert lines[-1].startswith('[DONE')
    assert '0.900/0.900 s' in lines[-1] and 'actual x1.00' in lines[-1]
