"""
The live BLE source: bleak's BleakScanner in its own asyncio thread (no rclpy).

Advertisements carrying Apple manufacturer data are handed over a bounded queue, each with
its monotonic receive time (bleak gives none; the node turns it into a vehicle-clock stamp).
The thread supervises the scan and restarts it with exponential backoff:

- no adapter / no central role / adapter powered off / org.bluez not on the bus / D-Bus
  gone: reported as the fault state, retried;
- a scan that silently stops delivering (a known bluetoothd failure after hours, and what
  a stopped kernel scan looks like): no advertisement at all (any company: phones, tools and
  other tags count) for ``stall_timeout_s`` → STALLED, the scan is torn down and restarted.

Each attempt runs in a fresh event loop so bleak's per-loop BlueZ manager re-reads the
adapter and device objects from scratch after bluetoothd restarts. After a fault the state
stays faulted until an advertisement arrives again, so a restarted-but-silent scan never
looks healthy.
"""

from __future__ import annotations

import asyncio
import enum
import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from ros_cw_safety.ble.ibeacon import APPLE_COMPANY_ID, IBEACON_PREFIX
from ros_cw_safety.config import meta, validate

LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class ScannerConfig:
    """bleak scan supervision."""

    adapter: str = field(default='', metadata=meta(
        'Bluetooth adapter (e.g. hci0); empty: the first powered adapter with the central role.'))
    scanning_mode: str = field(default='active', metadata=meta(
        'active: SetDiscoveryFilter + StartDiscovery; passive: an AdvertisementMonitor with an '
        'iBeacon or_pattern (BlueZ >= 5.56 with --experimental).', choices=('active', 'passive')))
    stall_timeout_s: float = field(default=20.0, metadata=meta(
        'No advertisement at all for this long while scanning: the scan is stalled (ERROR) and '
        'restarted.', min=1.0, max=30.0))
    health_check_period_s: float = field(default=1.0, metadata=meta(
        'How often the scan thread checks BlueZ (name owner, adapter powered).',
        min=0.1, max=10.0))
    backoff_initial_s: float = field(default=0.5, metadata=meta(
        'Delay before the first restart after a fault; doubled per consecutive fault.',
        min=0.05, max=60.0))
    backoff_max_s: float = field(default=10.0, metadata=meta(
        'Longest restart delay.', min=0.1, max=300.0))
    queue_size: int = field(default=4096, metadata=meta(
        'Advertisements buffered between the scan thread and the node (dropped beyond).',
        min=16, max=1_000_000))

    def __post_init__(self) -> None:
        validate(self)


class ScanState(enum.Enum):
    """Scanner state as reported on /diagnostics."""

    STARTING = 'starting'
    SCANNING = 'scanning'
    NO_ADAPTER = 'no_adapter'
    ADAPTER_OFF = 'adapter_off'
    BLUEZ_UNAVAILABLE = 'bluez_unavailable'
    STALLED = 'stalled'
    FAILED = 'failed'  # any other scan error
    STOPPED = 'stopped'


@dataclass(frozen=True)
class Advertisement:
    """One Apple-company advertisement as received (not yet parsed)."""

    rx_monotonic_ns: int  # time.monotonic_ns() in the detection callback
    address: str
    rssi: int
    tx_power: int | None
    manufacturer_data: dict[int, bytes]


@dataclass(frozen=True)
class ScannerStatus:
    """Snapshot of the scan thread for the node's health report."""

    state: ScanState
    message: str
    healthy: bool  # scanning and advertisements flowing since the last fault
    recovering: bool  # scanning again after a fault, no advertisement since
    last_fault: str  # the last fault's state and message ('' if none yet)
    restarts: int
    adverts_total: int
    apple_total: int
    dropped: int
    last_advert_age_s: float  # since the last advertisement of any kind (inf: none yet)
    scanning_for_s: float  # since the current scan started (0 when not scanning)


class _Fault(Exception):
    def __init__(self, state: ScanState, message: str) -> None:
        super().__init__(message)
        self.state = state


class BleScanner:
    """bleak scan in a background thread, advertisements on :attr:`queue`."""

    def __init__(self, cfg: ScannerConfig, wake: Callable[[], None] | None = None) -> None:
        self.cfg = cfg
        self.queue: queue.Queue[Advertisement] = queue.Queue(cfg.queue_size)
        self._wake = wake or (lambda: None)
        self._lock = threading.Lock()
        self._state = ScanState.STARTING
        self._message = 'starting'
        self._faulted = False
        self._last_fault = ''
        self._restarts = 0
        self._adverts = 0
        self._apple = 0
        self._dropped = 0
        self._last_advert = 0  # monotonic ns
        self._scan_started = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- public ---------------------------------------------------------------------------
    def start(self) -> None:
        """Start the scan thread."""
        self._thread = threading.Thread(target=self._run, name='ble_scanner', daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 3.0) -> None:
        """Stop scanning and join the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def status(self) -> ScannerStatus:
        """A consistent snapshot of the scan state."""
        now = time.monotonic_ns()
        with self._lock:
            last = self._last_advert
            age = (now - last) * 1e-9 if last else float('inf')
            scanning = self._state is ScanState.SCANNING
            return ScannerStatus(
                state=self._state, message=self._message,
                healthy=scanning and not self._faulted and last > 0,
                recovering=scanning and self._faulted, last_fault=self._last_fault,
                restarts=self._restarts, adverts_total=self._adverts,
                apple_total=self._apple, dropped=self._dropped, last_advert_age_s=age,
                scanning_for_s=(now - self._scan_started) * 1e-9 if scanning else 0.0)

    # --- scan thread ----------------------------------------------------------------------
    def _set(self, state: ScanState, message: str) -> None:
        with self._lock:
            if state not in (ScanState.SCANNING, ScanState.STARTING, ScanState.STOPPED):
                self._faulted = True
                self._last_fault = f'{state.value}: {message}'
            if state is ScanState.SCANNING:
                self._scan_started = time.monotonic_ns()
            self._state, self._message = state, message
        LOG.info('scanner %s: %s', state.value, message)

    def _on_detection(self, device: Any, adv: Any) -> None:
        # bleak's callback, in the scan thread's loop: never block, never raise.
        now = time.monotonic_ns()
        md = adv.manufacturer_data
        with self._lock:
            self._adverts += 1
            self._last_advert = now
            if self._state is ScanState.SCANNING:
                self._faulted = False
        payload = md.get(APPLE_COMPANY_ID) if md else None
        if payload is None:
            return
        # Cheap pre-filter: only iBeacon-typed Apple payloads (malformed ones included, so
        # the node can count them) cross the thread boundary.
        if payload[:1] != IBEACON_PREFIX[:1]:
            return
        item = Advertisement(now, device.address, int(adv.rssi), adv.tx_power, dict(md))
        try:
            self.queue.put_nowait(item)
        except queue.Full:
            with self._lock:
                self._dropped += 1
            return
        with self._lock:
            self._apple += 1
        self._wake()

    def _run(self) -> None:
        backoff = self.cfg.backoff_initial_s
        first = True
        while not self._stop.is_set():
            if not first:
                with self._lock:
                    self._restarts += 1
            first = False
            loop = asyncio.new_event_loop()
            t0 = time.monotonic()
            try:
                loop.run_until_complete(self._session())
            except _Fault as fault:
                self._set(fault.state, str(fault))
            except Exception as err:  # noqa: BLE001 - any scan error is reported and retried
                self._set(ScanState.FAILED, f'{type(err).__name__}: {err}')
            finally:
                _close_loop(loop)
            if self._stop.is_set():
                break
            # A scan that ran a good while before failing starts the backoff again.
            if time.monotonic() - t0 > 4 * self.cfg.backoff_max_s:
                backoff = self.cfg.backoff_initial_s
            self._stop.wait(backoff)
            backoff = min(backoff * 2.0, self.cfg.backoff_max_s)
        self._set(ScanState.STOPPED, 'stopped')

    async def _session(self) -> None:
        from bleak import BleakScanner
        from bleak.assigned_numbers import AdvertisementDataType
        from bleak.exc import (
            BleakBluetoothNotAvailableError,
            BleakBluetoothNotAvailableReason,
            BleakDBusError,
            BleakError,
        )
        from dbus_fast import BusType, Message, MessageType
        from dbus_fast.aio import MessageBus

        cfg = self.cfg
        bluez: dict[str, Any] = {}
        if cfg.adapter:
            bluez['adapter'] = cfg.adapter
        if cfg.scanning_mode == 'passive':
            pattern = (0, AdvertisementDataType.MANUFACTURER_SPECIFIC_DATA,
                       APPLE_COMPANY_ID.to_bytes(2, 'little') + IBEACON_PREFIX)
            bluez['or_patterns'] = [pattern]
        # Our own bus connection for health checks: bleak's manager does not notice
        # org.bluez leaving the bus (only the bus itself dying).
        try:
            health_bus = await asyncio.wait_for(MessageBus(bus_type=BusType.SYSTEM).connect(),
                                                5.0)
        except (TimeoutError, OSError, EOFError, ValueError) as err:
            raise _Fault(ScanState.BLUEZ_UNAVAILABLE, f'system D-Bus unreachable: {err}') from err

        async def call(**kw: Any) -> Any:
            reply = await asyncio.wait_for(health_bus.call(Message(**kw)), 3.0)
            if reply.message_type == MessageType.ERROR:
                raise _Fault(ScanState.BLUEZ_UNAVAILABLE, f'{reply.error_name}: {reply.body}')
            return reply.body

        async def check_bluez() -> str:
            owner = await call(destination='org.freedesktop.DBus', path='/org/freedesktop/DBus',
                               interface='org.freedesktop.DBus', member='NameHasOwner',
                               signature='s', body=['org.bluez'])
            if not owner[0]:
                raise _Fault(ScanState.BLUEZ_UNAVAILABLE, 'BlueZ (org.bluez) is not running')
            return owner

        scanner = None
        try:
            await check_bluez()
            scanner = BleakScanner(self._on_detection, scanning_mode=cfg.scanning_mode,
                                   bluez=bluez)
            try:
                await asyncio.wait_for(scanner.start(), 10.0)
            except BleakBluetoothNotAvailableError as err:
                reason = err.args[1] if len(err.args) > 1 else None
                state = (ScanState.ADAPTER_OFF
                         if reason is BleakBluetoothNotAvailableReason.POWERED_OFF
                         else ScanState.NO_ADAPTER)
                raise _Fault(state, str(err.args[0] if err.args else err)) from err
            except BleakDBusError as err:
                raise _Fault(ScanState.FAILED, f'BlueZ refused the scan: {err}') from err
            except BleakError as err:
                msg = str(err)
                state = ScanState.NO_ADAPTER if 'not found' in msg else ScanState.FAILED
                raise _Fault(state, msg) from err
            adapter_path = f'/org/bluez/{cfg.adapter}' if cfg.adapter else None
            if adapter_path is None:
                from bleak.backends.bluezdbus.manager import get_global_bluez_manager

                adapter_path = (await get_global_bluez_manager()).get_default_adapter()
            self._set(ScanState.SCANNING, f'{cfg.scanning_mode} scan on {adapter_path}')
            started = time.monotonic_ns()
            while not self._stop.is_set():
                await asyncio.sleep(cfg.health_check_period_s)
                await check_bluez()
                powered = await call(destination='org.bluez', path=adapter_path,
                                     interface='org.freedesktop.DBus.Properties', member='Get',
                                     signature='ss', body=['org.bluez.Adapter1', 'Powered'])
                if not powered[0].value:
                    raise _Fault(ScanState.ADAPTER_OFF, f'{adapter_path} is powered off')
                with self._lock:
                    last = max(self._last_advert, started)
                silent_s = (time.monotonic_ns() - last) * 1e-9
                if silent_s > cfg.stall_timeout_s:
                    raise _Fault(ScanState.STALLED,
                                 f'no advertisement for {silent_s:.0f} s: scan stalled, '
                                 'restarting')
        finally:
            if scanner is not None:
                try:
                    await asyncio.wait_for(scanner.stop(), 2.0)
                except Exception:  # noqa: BLE001 - BlueZ may be gone; nothing to stop then
                    pass
            health_bus.disconnect()


def _close_loop(loop: asyncio.AbstractEventLoop) -> None:
    try:
        pending = [t for t in asyncio.all_tasks(loop) if not t.done()]
        for t in pending:
            t.cancel()
        if pending:
            loop.run_until_complete(asyncio.wait(pending, timeout=1.0))
        loop.run_until_complete(loop.shutdown_asyncgens())
    except Exception:  # noqa: BLE001 - best effort teardown of a failed session
        pass
    finally:
        loop.close()
