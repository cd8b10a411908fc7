"""
``vlp16_driver``: VLP-16 UDP packets (or a pcap) -> one PointCloud2 per revolution.

Publishes ``velodyne_points`` (sensor_msgs/PointCloud2, POINT_DTYPE: x y z intensity ring
return_type time, frame ``frame_id``, SENSOR_QOS), stamped with the vehicle-clock time of the
revolution's first (or last) point, and its health on /diagnostics at 1 Hz: packet rate,
revolutions/s, measured rpm, lost / malformed / late packets, last packet age, the kernel's
receive buffer, the clock mapping and the position packets' PPS/NMEA state. No packet for
``stale_timeout_s`` is an ERROR (published at once, not at the next 1 Hz report); the node
recovers by itself when packets return.

The executor never touches a socket or a packet. A worker thread reads the socket (or pcap)
every 20 ms: the packets queued in the kernel meanwhile come as one (N, 1206) array (kernel
receive stamps, so the wait costs no timing accuracy), go through the RevolutionAssembler in
one call, and a finished revolution is handed to the executor through a guard condition. The
executor wakes about ten times a second to publish (an rclpy wake-up costs ~0.5 ms of CPU; a
timer polling a queue at the packet rate would cost more than the decoding).
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from rclpy.node import Node
from ros_cw_safety.config import meta, validate
from ros_cw_safety.contract import FRAME_SENSOR, TOPIC_POINTS
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.ros.diagnostics import ERROR, OK, WARN, HealthReporter
from ros_cw_safety.ros.node_main import log_effective_config, main_for
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.pointcloud2 import to_msg
from ros_cw_safety.ros.qos import SENSOR_QOS
from ros_cw_safety.ros.stamps import ns_to_stamp
from ros_cw_safety.velodyne import vlp16
from ros_cw_safety.velodyne.clock import ClockConfig
from ros_cw_safety.velodyne.decoder import Vlp16DecoderConfig
from ros_cw_safety.velodyne.position import PositionPacketError, decode_position
from ros_cw_safety.velodyne.revolution import (
    CutWatch,
    Revolution,
    RevolutionAssembler,
    RevolutionConfig,
)
from ros_cw_safety.velodyne.sources import Packet, PcapSource, SourceError, UdpSource
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

# 20 ms: batches of ~30 packets at 1508 packets/s keep the per-call numpy overhead small;
# a revolution is published at most ~20 ms after its last packet.
_READ_PERIOD_S = 0.02
# Packets are held until a read passes the cut (one assembly per revolution), or at most this
# long / this many when the azimuths say nothing.
_MAX_HOLD_S = 0.1
_MAX_HOLD_PACKETS = 1024
# Revolutions waiting for the executor; beyond this the oldest are dropped (live) or the
# reader waits (pcap), so a stalled executor cannot grow memory without bound.
_MAX_PENDING = 8


@dataclass(frozen=True)
class Vlp16DriverConfig:
    """Parameters of the vlp16_driver node."""

    input: str = field(default='udp', metadata=meta(
        'Packet source: live UDP or a pcap file.', choices=('udp', 'pcap')))
    bind_address: str = field(default='0.0.0.0', metadata=meta(
        'Local address to bind the UDP sockets to.'))
    port: int = field(default=vlp16.DATA_PORT, metadata=meta(
        'UDP port of the data packets.', min=1, max=65535))
    position_port: int = field(default=vlp16.POSITION_PORT, metadata=meta(
        'UDP port of the position (GPS/PPS) packets; 0 disables.', min=0, max=65535))
    sensor_ip: str = field(default='', metadata=meta(
        "Accept packets from this source IP only ('' = any)."))
    recv_buffer_bytes: int = field(default=8 * 1024 * 1024, metadata=meta(
        'Requested socket receive buffer, bytes (the granted size is reported; raise '
        'net.core.rmem_max to get more).', min=65536, max=1 << 30))
    pcap_path: str = field(default='', metadata=meta('pcap file when input is pcap.'))
    pcap_rate: float = field(default=1.0, metadata=meta(
        'pcap replay speed: 1.0 = recorded speed, 0 = as fast as possible.', min=0.0,
        max=1000.0))
    pcap_loop: bool = field(default=False, metadata=meta('Replay the pcap in a loop.'))
    pcap_wait_for_subscriber_s: float = field(default=0.0, metadata=meta(
        'pcap: start the replay only once a subscriber of the clouds is matched, waiting at '
        'most this long, s (0 = start at once; best-effort clouds sent before discovery are '
        'lost).', min=0.0, max=600.0))
    frame_id: str = field(default=FRAME_SENSOR, metadata=meta('frame_id of the clouds.'))
    stamp_at: str = field(default='first', metadata=meta(
        "Stamp a revolution with its first or last point's time.", choices=('first', 'last')))
    cut_angle_deg: float = field(default=0.0, metadata=meta(
        'Azimuth where revolutions are cut, deg clockwise from the sensor front.',
        min=0.0, max=360.0))
    min_range_m: float = field(default=vlp16.MIN_RANGE_M, metadata=meta(
        'Drop points closer than this, m.', min=0.0, max=200.0))
    max_range_m: float = field(default=130.0, metadata=meta(
        'Drop points farther than this, m.', min=0.1, max=250.0))
    fov_min_deg: float = field(default=0.0, metadata=meta(
        'Start of the kept azimuth sector, deg (may wrap through 0).', min=0.0, max=360.0))
    fov_max_deg: float = field(default=360.0, metadata=meta(
        'End of the kept azimuth sector, deg.', min=0.0, max=360.0))
    drop_identical_second_return: bool = field(default=True, metadata=meta(
        'Dual return: drop a second return identical to the first.'))
    vertical_offset_correction: bool = field(default=True, metadata=meta(
        "Apply the manual's per-laser vertical origin offsets to z."))
    stale_timeout_s: float = field(default=0.5, metadata=meta(
        'No packet for this long is an ERROR on /diagnostics, s.', min=0.05, max=60.0))

    def __post_init__(self) -> None:
        validate(self)
        if self.input == 'pcap' and not self.pcap_path:
            raise ConfigError('pcap_path: required when input is pcap')

    def revolution_config(self) -> RevolutionConfig:
        """The core's config (raises ConfigError for inconsistent values)."""
        return RevolutionConfig(
            cut_angle_deg=self.cut_angle_deg, stamp_at=self.stamp_at,
            decoder=Vlp16DecoderConfig(
                min_range_m=self.min_range_m, max_range_m=self.max_range_m,
                fov_min_deg=self.fov_min_deg, fov_max_deg=self.fov_max_deg,
                drop_identical_second_return=self.drop_identical_second_return,
                vertical_offset_correction=self.vertical_offset_correction),
            clock=ClockConfig())


class Vlp16Driver(Node):
    """Reads VLP-16 packets and publishes one PointCloud2 per revolution."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('vlp16_driver', **kwargs)
        self.cfg: Vlp16DriverConfig = declare_config(self, Vlp16DriverConfig)
        self.assembler = RevolutionAssembler(self.cfg.revolution_config())
        log_effective_config(self, self.cfg)
        try:
            if self.cfg.input == 'udp':
                self.source = UdpSource(self.cfg.bind_address, self.cfg.port,
                                        self.cfg.position_port, self.cfg.sensor_ip,
                                        self.cfg.recv_buffer_bytes)
            else:
                self.source = PcapSource(self.cfg.pcap_path, self.cfg.pcap_rate,
                                         self.cfg.pcap_loop, self.cfg.port,
                                         self.cfg.position_port or -1)
        except SourceError as err:
            raise ConfigError(f'{"pcap_path" if self.cfg.input == "pcap" else "port"}: '
                              f'{err}') from err
        self.pub = self.create_publisher(PointCloud2, TOPIC_POINTS, SENSOR_QOS)
        self.health = HealthReporter(self, hardware_id=f'vlp16 {self.cfg.input}')
        self.health.on_publish(self._health)
        self._last_packet_mono: float | None = None
        self._stale = False
        self._warned_products: set[int] = set()
        self._errors = 0
        self._position: dict[str, object] = {}
        self._position_packets = 0
        self._bad_position_packets = 0
        self._last_report = (time.monotonic(), 0, 0)  # mono, packets, revolutions
        self._published = 0
        self._publish_drops = 0
        # worker -> executor: finished revolutions and stale/recovered events
        self._pending: collections.deque[Revolution] = collections.deque()
        self._events: collections.deque[tuple[str, float]] = collections.deque()
        self._drained = threading.Event()
        self._stop = threading.Event()
        self._wake = self.create_guard_condition(self._on_ready)
        self._worker = threading.Thread(target=self._work, name='vlp16-reader', daemon=True)
        self._worker.start()
        if self.cfg.input == 'udp':
            self.get_logger().info(
                f'listening on {self.cfg.bind_address}:{self.cfg.port} (position '
                f'{self.cfg.position_port}); receive buffer granted '
                f'{self.source.granted_buffer_bytes} bytes')

    # --- worker thread (no executor, no rclpy but the guard condition) ----------------------
    def _work(self) -> None:
        while not self._stop.is_set():
            try:
                self._work_loop()
            except Exception as err:  # noqa: BLE001 - the reader must outlive any surprise
                self._errors += 1
                self.get_logger().error(f'packet reader failed, restarting it: {err!r}',
                                        throttle_duration_sec=5.0)
                self._stop.wait(0.1)

    def _work_loop(self) -> None:
        timeout = min(0.05, self.cfg.stale_timeout_s / 2)
        pcap = self.cfg.input == 'pcap'
        watch = CutWatch(self.cfg.cut_angle_deg)
        hold = np.zeros((_MAX_HOLD_PACKETS, vlp16.DATA_PACKET_SIZE), np.uint8)
        hold_stamps = np.zeros(_MAX_HOLD_PACKETS, np.int64)
        hold_ok = np.zeros(_MAX_HOLD_PACKETS, bool)
        held, held_since = 0, 0.0
        if pcap and self.cfg.pcap_wait_for_subscriber_s > 0:
            deadline = time.monotonic() + self.cfg.pcap_wait_for_subscriber_s
            while not self._stop.is_set() and time.monotonic() < deadline and \
                    self.pub.get_subscription_count() == 0:
                self._stop.wait(0.05)
        while not self._stop.is_set():
            t0 = time.monotonic()
            data, positions = self.source.read(timeout)
            for p in positions:
                self._on_position(p)
            now = time.monotonic()
            revs: list[Revolution] = []
            notify = False
            if data.n:
                self._last_packet_mono = now
                if self._stale:
                    self._stale = False
                    self._events.append(('back', 0.0))
                    notify = True
                push_now = watch.passes_cut(data.payloads)
                if held == 0:
                    held_since = now
                take = min(data.n, _MAX_HOLD_PACKETS - held)
                hold[held:held + take] = data.payloads[:take]
                hold_stamps[held:held + take] = data.stamps_ns[:take]
                hold_ok[held:held + take] = data.size_ok[:take]
                held += take
                if push_now or held >= _MAX_HOLD_PACKETS or now - held_since >= _MAX_HOLD_S:
                    revs += self._push(hold[:held], hold_stamps[:held], hold_ok[:held])
                    held = 0
                if take < data.n:  # more than the hold takes (a backlog): push the rest too
                    revs += self._push(data.payloads[take:], data.stamps_ns[take:],
                                       data.size_ok[take:])
                if set(self.assembler.stats.unexpected_products) - self._warned_products:
                    notify = True
            age = self._age(now)
            if not self._stale and age is not None and age > self.cfg.stale_timeout_s:
                self._stale = True
                if held:
                    revs += self._push(hold[:held], hold_stamps[:held], hold_ok[:held])
                    held = 0
                watch.reset()
                tail = self.assembler.flush()  # the last data before the outage is still news
                if tail is not None:
                    revs.append(tail)
                self._events.append(('stale', age))
                notify = True
            if revs:
                self._hand_over(revs, pcap)
                notify = True
            if notify:
                self._wake.trigger()
            if data.n:
                # let the next packets gather in the kernel buffer: one wake-up per period
                rest = _READ_PERIOD_S - (time.monotonic() - t0)
                if rest > 0:
                    self._stop.wait(rest)

    def _push(self, payloads: np.ndarray, stamps_ns: np.ndarray,
              size_ok: np.ndarray) -> list[Revolution]:
        try:
            return self.assembler.push(payloads, stamps_ns, size_ok=size_ok)
        except Exception as err:  # noqa: BLE001 - nothing in a packet may stop us
            self._errors += 1
            self.get_logger().error(f'decoding failed: {err!r}', throttle_duration_sec=5.0)
            return []

    def _hand_over(self, revs: list[Revolution], wait: bool) -> None:
        if wait:  # pcap: never drop, wait for the executor instead
            while len(self._pending) >= _MAX_PENDING and not self._stop.is_set():
                self._drained.clear()
                self._wake.trigger()
                self._drained.wait(0.1)
        self._pending.extend(revs)
        while len(self._pending) > _MAX_PENDING:
            self._pending.popleft()
            self._publish_drops += 1

    # --- executor callbacks -----------------------------------------------------------------
    def _on_ready(self) -> None:
        while self._events:
            what, age = self._events.popleft()
            if what == 'stale':
                self.get_logger().error(f'no VLP-16 packets for {age:.2f} s',
                                        throttle_duration_sec=5.0)
            else:
                self.get_logger().info('packets are back')
            self.health.publish()
        while self._pending:
            self._publish(self._pending.popleft())
        self._drained.set()
        self._warn_products()

    def _publish(self, rev: Revolution) -> None:
        header = Header(frame_id=self.cfg.frame_id)
        header.stamp = ns_to_stamp(rev.stamp_ns)
        self.pub.publish(to_msg(rev.points, header))
        self._published += 1

    def _on_position(self, packet: Packet) -> None:
        self._position_packets += 1
        try:
            rep = decode_position(packet.payload)
        except PositionPacketError:
            self._bad_position_packets += 1
            return
        self._position = {'pps': rep.pps, 'gps_fix': rep.fix_valid,
                          'nmea': rep.nmea[:82] if rep.nmea_valid else ''}

    def _warn_products(self) -> None:
        new = set(self.assembler.stats.unexpected_products) - self._warned_products
        for p in sorted(new):
            self.get_logger().warn(f'unexpected product byte 0x{p:02x}; decoding with the '
                                   'VLP-16 layout')
        self._warned_products |= new

    def _age(self, now: float) -> float | None:
        if self._last_packet_mono is None:
            return None
        return now - self._last_packet_mono

    def _health(self) -> tuple[int, str, dict[str, object]]:
        st = self.assembler.stats
        now = time.monotonic()
        t0, p0, r0 = self._last_report
        dt = max(now - t0, 1e-6)
        self._last_report = (now, st.packets, self._published)
        src = self.source.stats()
        age = self._age(now)
        values: dict[str, object] = {
            'input': self.cfg.input,
            'packet_rate_hz': (st.packets - p0) / dt,
            'revolutions_per_s': (self._published - r0) / dt,
            'rpm': st.rpm,
            'packets': st.packets,
            'lost_packets': st.lost_packets,
            'malformed_packets': st.malformed_packets,
            'late_packets': st.late_packets,
            'publish_drops': self._publish_drops,
            'last_packet_age_s': -1.0 if age is None else age,
            'return_mode': {0x37: 'strongest', 0x38: 'last', 0x39: 'dual'}.get(
                st.last_return_mode, f'0x{st.last_return_mode:02x}'),
            'product': f'0x{st.last_product:02x}',
            'clock_state': self.assembler.clock.state,
            # offset of the sensor clock from the host's hour, in (-30, 30] min
            'clock_offset_ms': ((self.assembler.clock.offset_ns or 0) * 1e-6 + 1.8e6) % 3.6e6
            - 1.8e6,
            'clock_jumps': self.assembler.clock.jumps,
            'hour_rollovers': self.assembler.clock.rollovers,
            'position_packets': self._position_packets,
            'decode_errors': self._errors,
        }
        for reason, count in dict(st.malformed_by_reason).items():
            values[f'malformed_{reason.replace(" ", "_")}'] = count
        if self.cfg.input == 'udp':
            values['recv_buffer_bytes'] = self.source.granted_buffer_bytes
            values['filtered_packets'] = src.get('filtered', 0)
        values.update(self._position)
        if age is None:
            return ERROR, 'no VLP-16 packets received yet', values
        if age > self.cfg.stale_timeout_s:
            if getattr(self.source, 'finished', False):
                return ERROR, f'pcap finished; no packets for {age:.1f} s', values
            return ERROR, f'no VLP-16 packets for {age:.1f} s', values
        if self.assembler.clock.state != 'locked':
            return WARN, f'sensor clock {self.assembler.clock.state}', values
        return OK, f'{values["revolutions_per_s"]:.1f} revolutions/s', values

    def close(self) -> None:
        """Stop the worker thread and release the socket."""
        self._stop.set()
        self.source.close()
        self._worker.join(timeout=2.0)


main = main_for(Vlp16Driver)

if __name__ == '__main__':
    main()
