"""
``ble_scanner``: iBeacon sightings from bleak (BlueZ over D-Bus) on ``ble/sightings``.

bleak runs in its own thread (:class:`~ros_cw_safety.ble.scanner.BleScanner`); each
advertisement is queued with its monotonic receive time and a guard condition wakes the
executor, which parses, ranges and publishes it at once: one DiagnosticArray per sighting,
header stamp = the node clock at the moment the advertisement was received (so sim time works
too). QoS: reliable (sightings are sparse, ~1 Hz per tag: losing one hurts the distance
series more than the few bytes cost; best-effort subscribers still match).

/diagnostics: the node status (ERROR when there is no adapter, BlueZ is gone or the scan
stalled; WARN while scanning without an advertisement yet), plus one status per beacon with
its sighting rate and last-sighting age.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.time import Time
from ros_cw_safety import contract
from ros_cw_safety.ble.ranging import RangingConfig
from ros_cw_safety.ble.registry import WorkerRegistry
from ros_cw_safety.ble.scanner import BleScanner, ScannerConfig, ScanState
from ros_cw_safety.ble.sightings import SightingProcessor
from ros_cw_safety.config import meta, validate
from ros_cw_safety.ros.diagnostics import ERROR, OK, WARN, HealthReporter, make_status
from ros_cw_safety.ros.node_main import log_effective_config, main_for
from ros_cw_safety.ros.params import declare_config
from ros_cw_safety.ros.qos import RELIABLE_QOS
from ros_cw_safety.rosenv import config_dir


@dataclass(frozen=True)
class BleScannerNodeConfig:
    """Parameters of the ble_scanner node."""

    workers_file: str = field(default='', metadata=meta(
        'Worker registry YAML; empty: workers.yaml in the config folder.'))
    report_unknown_beacons: bool = field(default=True, metadata=meta(
        'Publish sightings of iBeacons not in the registry (known=false).'))
    rate_window_s: float = field(default=10.0, metadata=meta(
        'Window of the per-beacon sighting rate on /diagnostics.', min=1.0, max=600.0))
    beacon_stale_s: float = field(default=10.0, metadata=meta(
        'A registered beacon unheard for this long is WARN on /diagnostics.', min=0.5))
    scanner: ScannerConfig = field(default_factory=ScannerConfig)
    ranging: RangingConfig = field(default_factory=RangingConfig)

    def __post_init__(self) -> None:
        validate(self)


_FAULT_STATES = {ScanState.NO_ADAPTER, ScanState.ADAPTER_OFF, ScanState.BLUEZ_UNAVAILABLE,
                 ScanState.STALLED, ScanState.FAILED}


class BleScannerNode(Node):
    """bleak scan -> parsed, ranged sightings."""

    def __init__(self, **kwargs) -> None:  # noqa: ANN003 - forwarded to Node
        super().__init__('ble_scanner', **kwargs)
        self.cfg: BleScannerNodeConfig = declare_config(self, BleScannerNodeConfig)
        log_effective_config(self, self.cfg)
        path = self.cfg.workers_file or str(config_dir() / 'workers.yaml')
        self.registry = WorkerRegistry.load(path)
        self.processor = SightingProcessor(
            self.registry, self.cfg.ranging, report_unknown=self.cfg.report_unknown_beacons,
            rate_window_s=self.cfg.rate_window_s)
        self.pub = self.create_publisher(DiagnosticArray, contract.TOPIC_SIGHTINGS, RELIABLE_QOS)
        self._published = 0
        self._wake = self.create_guard_condition(self._drain)
        self.scanner = BleScanner(self.cfg.scanner, wake=self._wake.trigger)
        self.health = HealthReporter(self, f'bluez:{self.cfg.scanner.adapter or "default"}',
                                     extra=self._beacon_statuses)
        self.health.on_publish(self._health)
        # Guard-condition wakes can coalesce; a slow timer drains whatever is left.
        self.create_timer(0.1, self._drain)
        self.scanner.start()
        self.get_logger().info(f'{len(self.registry)} registered worker(s) from {path}')

    def _drain(self) -> None:
        now_ros = self.get_clock().now().nanoseconds
        now_mono = time.monotonic_ns()
        while True:
            try:
                adv = self.scanner.queue.get_nowait()
            except queue.Empty:
                return
            stamp_ns = now_ros - (now_mono - adv.rx_monotonic_ns)
            s = self.processor.process(stamp_ns, adv.address, adv.rssi, adv.manufacturer_data)
            if s is None:
                continue
            msg = DiagnosticArray()
            msg.header.stamp = Time(nanoseconds=stamp_ns).to_msg()
            msg.header.frame_id = contract.FRAME_SENSOR
            worker = self.registry.lookup(s.beacon)
            msg.status.append(make_status(
                f'beacon/{s.beacon}', OK, worker.name if worker else 'unknown beacon',
                s.values(), hardware_id=s.address))
            self.pub.publish(msg)
            self._published += 1

    def _health(self) -> tuple[int, str, dict]:
        st = self.scanner.status()
        values = {
            'state': st.state.value, 'restarts': st.restarts, 'last_fault': st.last_fault,
            'advertisements': st.adverts_total, 'sightings_published': self._published,
            'queue_dropped': st.dropped,
            'last_advertisement_age_s': (st.last_advert_age_s
                                         if st.last_advert_age_s != float('inf') else -1.0),
            **{f'{k}_count': v for k, v in self.processor.counters.items()},
        }
        now = self.get_clock().now().nanoseconds
        stats = self.processor.stats(now)
        values['beacons_in_view'] = sum(1 for b in stats
                                        if b.last_age_s <= self.cfg.beacon_stale_s)
        if st.state in _FAULT_STATES:
            return ERROR, f'{st.state.value}: {st.message}', values
        if st.state is ScanState.SCANNING and st.healthy:
            return OK, f'scanning ({values["beacons_in_view"]} beacon(s) in view)', values
        if st.state is ScanState.SCANNING:
            if st.recovering:  # restarted after a fault, still silent: not healthy yet
                return ERROR, f'{st.last_fault} (scan restarted, no advertisement yet)', values
            return WARN, 'scanning, no advertisement yet', values
        return WARN, st.message, values

    def _beacon_statuses(self) -> list[DiagnosticStatus]:
        out = []
        prefix = self.get_fully_qualified_name().lstrip('/') or self.get_name()
        for b in self.processor.stats(self.get_clock().now().nanoseconds):
            level = OK if b.last_age_s <= self.cfg.beacon_stale_s or not b.known else WARN
            out.append(make_status(
                f'{prefix}/beacon/{b.beacon}', level,
                'in view' if b.last_age_s <= self.cfg.beacon_stale_s else 'not heard',
                {'worker_id': b.worker_id, 'known': b.known, 'sightings': b.count,
                 'rate_hz': b.rate_hz, 'last_sighting_age_s': b.last_age_s,
                 'distance_m': b.distance_m}))
        return out

    def close(self) -> None:
        """Stop the scan thread (called by run_node)."""
        self.scanner.stop()


main = main_for(BleScannerNode)

if __name__ == '__main__':
    main()
