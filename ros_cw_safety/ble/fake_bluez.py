r"""
A fake ``org.bluez`` service on a private D-Bus, driven by beacon datagrams.

It lets the *real* bleak BlueZ backend (and so the real ``ble_scanner`` node) run without a
Bluetooth adapter: bleak talks D-Bus to whatever owns ``org.bluez`` on the bus named by
``DBUS_SYSTEM_BUS_ADDRESS``. This process owns that name on a private ``dbus-daemon`` and
exports what bleak uses of BlueZ 5:

- ``/org/bluez/hci0``: ``org.bluez.Adapter1`` (Powered, Discovering, Roles incl. "central",
  SetDiscoveryFilter / StartDiscovery / StopDiscovery with per-client discovery sessions that
  end when the client leaves the bus) and ``org.bluez.AdvertisementMonitorManager1``
  (RegisterMonitor / UnregisterMonitor; the monitor's or_patterns are read back from the
  client and applied, and the monitor is Activate()d, as bluetoothd does) for passive scans;
- one ``org.bluez.Device1`` per advertiser (``ManufacturerData`` as ``a{qv}``, ``RSSI`` ``n``),
  added with InterfacesAdded on its first advertisement and updated with PropertiesChanged on
  every later one (RSSI always, ManufacturerData when it changed), removed after
  ``--device-timeout-s`` without advertisements, as bluetoothd does with temporary devices.

Advertisements come as UDP JSON datagrams (the simulator's beacon stream), one per
advertisement::

    {"stamp_ns": 1712345678901234567, "address": "C0:FF:EE:00:00:01", "rssi": -71,
     "tx_power": -63, "manufacturer_data": {"76": "0215<uuid><major><minor><power>"}}

or from a JSON-lines file (``--replay``), replayed with its original timing. Advertisements
are only delivered while a client scans (like a real adapter). Control datagrams
``{"control": "stall", "value": true}`` (deliver nothing while still "discovering": the known
BlueZ failure mode) and ``{"control": "powered", "value": false}`` drive fault tests.

Run (the bus first)::

    dbus-daemon --session --nofork --address=unix:path=/tmp/cw_bluez.sock &
    python -m ros_cw_safety.ble.fake_bluez --bus unix:path=/tmp/cw_bluez.sock \\
        --listen 127.0.0.1:47110
    DBUS_SYSTEM_BUS_ADDRESS=unix:path=/tmp/cw_bluez.sock python -m ros_cw_safety.nodes.ble_scanner

Written without ``from __future__ import annotations``: dbus-fast reads D-Bus signatures
from the annotations at class creation.
"""

import argparse
import asyncio
import json
import logging
import os
import signal
import subprocess
import sys
import time
from typing import Any

from dbus_fast import BusType, DBusError, Message, MessageType, PropertyAccess, Variant
from dbus_fast.aio import MessageBus
from dbus_fast.service import ServiceInterface, dbus_method, dbus_property

LOG = logging.getLogger('fake_bluez')
BLUEZ_NAME = 'org.bluez'
ADAPTER_PATH_FMT = '/org/bluez/{}'
MONITOR_IFACE = 'org.bluez.AdvertisementMonitor1'


def device_path(adapter_path: str, address: str) -> str:
    """BlueZ's object path of a device: /org/bluez/hci0/dev_AA_BB_CC_DD_EE_FF."""
    return f'{adapter_path}/dev_{address.upper().replace(":", "_")}'


def parse_advert(obj: Any) -> tuple[str, int, int | None, dict[int, bytes]]:
    """Validate one advertisement datagram; raises ValueError naming the problem."""
    if not isinstance(obj, dict):
        raise ValueError('datagram is not a JSON object')
    address = obj.get('address')
    if not isinstance(address, str) or len(address.split(':')) != 6:
        raise ValueError(f'bad address {address!r}')
    int(address.replace(':', ''), 16)
    rssi = obj.get('rssi')
    if isinstance(rssi, bool) or not isinstance(rssi, int) or not -127 <= rssi <= 20:
        raise ValueError(f'bad rssi {rssi!r}')
    tx = obj.get('tx_power')
    if tx is not None and (isinstance(tx, bool) or not isinstance(tx, int)
                           or not -127 <= tx <= 127):
        raise ValueError(f'bad tx_power {tx!r}')
    md_in = obj.get('manufacturer_data') or {}
    if not isinstance(md_in, dict):
        raise ValueError('manufacturer_data is not an object')
    md: dict[int, bytes] = {}
    for k, v in md_in.items():
        company = int(k)
        if not 0 <= company <= 0xFFFF:
            raise ValueError(f'bad company id {k!r}')
        md[company] = bytes.fromhex(v)
    return address.upper(), rssi, tx, md


class Device1(ServiceInterface):
    """One remote advertiser as bluetoothd exposes it."""

    def __init__(self, adapter_path: str, address: str) -> None:
        super().__init__('org.bluez.Device1')
        self.adapter_path = adapter_path
        self.address = address
        self.rssi = -127
        self.tx_power: int | None = None
        self.manufacturer_data: dict[int, bytes] = {}
        self.last_seen = time.monotonic()

    def update(self, rssi: int, tx_power: int | None, md: dict[int, bytes]) -> dict[str, Any]:
        """Apply one advertisement; returns the changed properties to signal."""
        changed: dict[str, Any] = {'RSSI': rssi}
        self.rssi = rssi
        if md and md != self.manufacturer_data:
            self.manufacturer_data = dict(md)
            changed['ManufacturerData'] = self._md_variant()
        if tx_power is not None and tx_power != self.tx_power:
            self.tx_power = tx_power
            changed['TxPower'] = tx_power
        self.last_seen = time.monotonic()
        return changed

    def _md_variant(self) -> dict[int, Variant]:
        return {k: Variant('ay', v) for k, v in self.manufacturer_data.items()}

    @dbus_property(access=PropertyAccess.READ)
    def Address(self) -> 's':  # noqa: F821, N802
        return self.address

    @dbus_property(access=PropertyAccess.READ)
    def AddressType(self) -> 's':  # noqa: F821, N802
        return 'random'

    @dbus_property(access=PropertyAccess.READ)
    def Alias(self) -> 's':  # noqa: F821, N802
        return self.address.replace(':', '-')

    @dbus_property(access=PropertyAccess.READ)
    def Adapter(self) -> 'o':  # noqa: F821, N802
        return self.adapter_path

    @dbus_property(access=PropertyAccess.READ)
    def Paired(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def Bonded(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def Trusted(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def Blocked(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def Connected(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def LegacyPairing(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def ServicesResolved(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def UUIDs(self) -> 'as':  # noqa: F821, N802, F722
        return []

    @dbus_property(access=PropertyAccess.READ)
    def RSSI(self) -> 'n':  # noqa: F821, N802
        return self.rssi

    @dbus_property(access=PropertyAccess.READ)
    def TxPower(self) -> 'n':  # noqa: F821, N802
        return self.tx_power if self.tx_power is not None else 0

    @dbus_property(access=PropertyAccess.READ)
    def ManufacturerData(self) -> 'a{qv}':  # noqa: F821, N802, F722
        return self._md_variant()


class Adapter1(ServiceInterface):
    """The local controller: discovery sessions per D-Bus client."""

    def __init__(self, owner: 'FakeBluez', address: str) -> None:
        super().__init__('org.bluez.Adapter1')
        self._owner = owner
        self.address = address
        self.powered = True
        self.sessions: set[str] = set()  # unique names of clients that StartDiscovery'd

    @property
    def discovering(self) -> bool:
        return bool(self.sessions)

    @dbus_method()
    def SetDiscoveryFilter(self, properties: 'a{sv}') -> None:  # noqa: F821, N802, F722
        if not self.powered:
            raise DBusError('org.bluez.Error.NotReady', 'Resource Not Ready')

    @dbus_method()
    def StartDiscovery(self) -> None:  # noqa: N802
        if not self.powered:
            raise DBusError('org.bluez.Error.NotReady', 'Resource Not Ready')
        was = self.discovering
        self.sessions.add(self._owner.current_sender)
        if not was:
            self.emit_properties_changed({'Discovering': True})

    @dbus_method()
    def StopDiscovery(self) -> None:  # noqa: N802
        sender = self._owner.current_sender
        if sender not in self.sessions:
            raise DBusError('org.bluez.Error.Failed', 'No discovery started')
        self.end_session(sender)

    def end_session(self, sender: str) -> None:
        if sender in self.sessions:
            self.sessions.discard(sender)
            if not self.discovering:
                self.emit_properties_changed({'Discovering': False})

    @dbus_method()
    def RemoveDevice(self, device: 'o') -> None:  # noqa: F821, N802
        self._owner.remove_device(device)

    @dbus_method()
    def GetDiscoveryFilters(self) -> 'as':  # noqa: F821, N802, F722
        return ['UUIDs', 'RSSI', 'Pathloss', 'Transport', 'DuplicateData', 'Discoverable',
                'Pattern']

    @dbus_property(access=PropertyAccess.READ)
    def Address(self) -> 's':  # noqa: F821, N802
        return self.address

    @dbus_property(access=PropertyAccess.READ)
    def AddressType(self) -> 's':  # noqa: F821, N802
        return 'public'

    @dbus_property(access=PropertyAccess.READ)
    def Name(self) -> 's':  # noqa: F821, N802
        return 'cw-safety-fake'

    @dbus_property(access=PropertyAccess.READ)
    def Alias(self) -> 's':  # noqa: F821, N802
        return 'cw-safety-fake'

    @dbus_property()
    def Powered(self) -> 'b':  # noqa: F821, N802
        return self.powered

    @Powered.setter
    def Powered(self, value: 'b') -> None:  # noqa: F821, N802
        self._owner.set_powered(value)

    @dbus_property(access=PropertyAccess.READ)
    def Discovering(self) -> 'b':  # noqa: F821, N802
        return self.discovering

    @dbus_property(access=PropertyAccess.READ)
    def Discoverable(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def Pairable(self) -> 'b':  # noqa: F821, N802
        return False

    @dbus_property(access=PropertyAccess.READ)
    def Roles(self) -> 'as':  # noqa: F821, N802, F722
        return ['central', 'peripheral']

    @dbus_property(access=PropertyAccess.READ)
    def UUIDs(self) -> 'as':  # noqa: F821, N802, F722
        return []

    @dbus_property(access=PropertyAccess.READ)
    def Modalias(self) -> 's':  # noqa: F821, N802
        return 'usb:v1D6Bp0246d0554'


class AdvertisementMonitorManager1(ServiceInterface):
    """Passive scanning: clients register AdvertisementMonitor1 objects with or_patterns."""

    def __init__(self, owner: 'FakeBluez') -> None:
        super().__init__('org.bluez.AdvertisementMonitorManager1')
        self._owner = owner
        # (client unique name, monitor path) -> or_patterns [(start, ad_type, bytes)] or None
        self.monitors: dict[tuple[str, str], list[tuple[int, int, bytes]] | None] = {}

    @dbus_method()
    def RegisterMonitor(self, application: 'o') -> None:  # noqa: F821, N802
        key = (self._owner.current_sender, application)
        if key in self.monitors:
            raise DBusError('org.bluez.Error.AlreadyExists', 'Already Exists')
        self.monitors[key] = None
        self._owner.spawn(self._activate(key))

    @dbus_method()
    def UnregisterMonitor(self, application: 'o') -> None:  # noqa: F821, N802
        if self.monitors.pop((self._owner.current_sender, application), 'absent') == 'absent':
            raise DBusError('org.bluez.Error.DoesNotExist', 'Does Not Exist')

    async def _activate(self, key: tuple[str, str]) -> None:
        # The client exports its monitor right after our reply: read its patterns back and
        # Activate() it, as bluetoothd does.
        sender, path = key
        for _ in range(50):
            await asyncio.sleep(0.02)
            if key not in self.monitors:
                return
            reply = await self._owner.bus.call(Message(
                destination=sender, path=path, interface='org.freedesktop.DBus.Properties',
                member='Get', signature='ss', body=[MONITOR_IFACE, 'Patterns']))
            if reply.message_type == MessageType.METHOD_RETURN:
                patterns = [(int(s), int(t), bytes(c)) for s, t, c in reply.body[0].value]
                self.monitors[key] = patterns
                await self._owner.bus.call(Message(
                    destination=sender, path=path, interface=MONITOR_IFACE, member='Activate'))
                LOG.info('monitor %s of %s active with %d pattern(s)', path, sender,
                         len(patterns))
                return
        LOG.warning('monitor %s of %s never answered; delivering unfiltered', path, sender)
        self.monitors[key] = []

    def matches(self, md: dict[int, bytes]) -> bool:
        """True when any monitor's or_patterns match this advertisement's AD structures."""
        # AD type 0xFF (manufacturer specific) content: company id (LE) + payload.
        ads = [(0xFF, k.to_bytes(2, 'little') + v) for k, v in md.items()]
        for patterns in self.monitors.values():
            if not patterns:  # not read back yet, or none: deliver everything
                return True
            for start, ad_type, content in patterns:
                for t, data in ads:
                    if t == ad_type and data[start:start + len(content)] == content:
                        return True
        return False

    @dbus_property(access=PropertyAccess.READ)
    def SupportedMonitorTypes(self) -> 'as':  # noqa: F821, N802, F722
        return ['or_patterns']

    @dbus_property(access=PropertyAccess.READ)
    def SupportedFeatures(self) -> 'as':  # noqa: F821, N802, F722
        return []


class FakeBluez:
    """The service: one adapter, its devices, the advertisement intake."""

    def __init__(self, bus: MessageBus, adapter: str = 'hci0',
                 device_timeout_s: float = 30.0, powered: bool = True) -> None:
        self.bus = bus
        self.adapter_path = ADAPTER_PATH_FMT.format(adapter)
        self.adapter = Adapter1(self, '00:1A:7D:DA:71:13')
        self.adapter.powered = powered
        self.monitor_manager = AdvertisementMonitorManager1(self)
        self.devices: dict[str, Device1] = {}
        self.device_timeout_s = device_timeout_s
        self.stalled = False
        self.current_sender = ''
        self.counters = {'received': 0, 'delivered': 0, 'not_scanning': 0, 'filtered': 0,
                         'bad': 0}
        self._tasks: set[asyncio.Task] = set()

    def spawn(self, coro: Any) -> None:
        """Run a background task, keeping a reference so it is not collected."""
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def start(self) -> None:
        """Export the adapter, own org.bluez and watch clients leave the bus."""
        self.bus.add_message_handler(self._note_sender)
        self.bus.export(self.adapter_path, self.adapter)
        self.bus.export(self.adapter_path, self.monitor_manager)
        await self.bus.call(Message(
            destination='org.freedesktop.DBus', path='/org/freedesktop/DBus',
            interface='org.freedesktop.DBus', member='AddMatch', signature='s',
            body=["type='signal',sender='org.freedesktop.DBus',member='NameOwnerChanged'"]))
        await self.bus.request_name(BLUEZ_NAME)
        self.spawn(self._expire_devices())

    def _note_sender(self, msg: Message) -> None:
        # dbus-fast's method handlers do not see the caller; bluetoothd keys discovery
        # sessions and monitors by it, so note it before dispatch (single-threaded loop).
        if msg.message_type == MessageType.METHOD_CALL:
            self.current_sender = msg.sender or ''
        elif (msg.message_type == MessageType.SIGNAL and msg.member == 'NameOwnerChanged'
              and len(msg.body) == 3 and msg.body[2] == ''):
            gone = msg.body[0]
            self.adapter.end_session(gone)
            for key in [k for k in self.monitor_manager.monitors if k[0] == gone]:
                del self.monitor_manager.monitors[key]
        return None

    @property
    def scanning(self) -> bool:
        """Whether anyone scans (active session or passive monitor) on a powered adapter."""
        return self.adapter.powered and (self.adapter.discovering
                                         or bool(self.monitor_manager.monitors))

    def set_powered(self, value: bool) -> None:
        """Power the adapter on/off (off ends every discovery session, like bluetoothd)."""
        value = bool(value)
        if value == self.adapter.powered:
            return
        self.adapter.powered = value
        changed: dict[str, Any] = {'Powered': value}
        if not value and self.adapter.sessions:
            self.adapter.sessions.clear()
            changed['Discovering'] = False
        self.adapter.emit_properties_changed(changed)

    def advertise(self, obj: Any) -> None:
        """Turn one datagram (parsed JSON) into Device1 property updates."""
        self.counters['received'] += 1
        if isinstance(obj, dict) and 'control' in obj:
            self.control(str(obj['control']), obj.get('value'))
            return
        try:
            address, rssi, tx, md = parse_advert(obj)
        except (ValueError, TypeError) as err:
            self.counters['bad'] += 1
            LOG.debug('bad datagram: %s', err)
            return
        if not self.scanning or self.stalled:
            self.counters['not_scanning'] += 1
            return
        if not self.adapter.discovering and not self.monitor_manager.matches(md):
            self.counters['filtered'] += 1
            return
        path = device_path(self.adapter_path, address)
        dev = self.devices.get(path)
        if dev is None:
            dev = self.devices[path] = Device1(self.adapter_path, address)
            dev.update(rssi, tx, md)
            self.bus.export(path, dev)  # InterfacesAdded with every property
        else:
            dev.emit_properties_changed(dev.update(rssi, tx, md))
        self.counters['delivered'] += 1

    def control(self, what: str, value: Any) -> None:
        """Fault injection: stall the scan, power the adapter off/on, drop devices."""
        LOG.info('control %s = %r', what, value)
        if what == 'stall':
            self.stalled = bool(value)
        elif what == 'powered':
            self.set_powered(bool(value))
        elif what == 'remove_devices':
            for path in list(self.devices):
                self.remove_device(path)

    def remove_device(self, path: str) -> None:
        """Remove a device object (InterfacesRemoved)."""
        if self.devices.pop(path, None) is not None:
            self.bus.unexport(path)

    async def _expire_devices(self) -> None:
        while True:
            await asyncio.sleep(min(1.0, self.device_timeout_s / 2))
            cutoff = time.monotonic() - self.device_timeout_s
            for path, dev in list(self.devices.items()):
                if dev.last_seen < cutoff:
                    self.remove_device(path)


class _Intake(asyncio.DatagramProtocol):
    def __init__(self, fake: FakeBluez) -> None:
        self._fake = fake

    def datagram_received(self, data: bytes, addr: Any) -> None:
        try:
            obj = json.loads(data)
        except (ValueError, UnicodeDecodeError):
            self._fake.counters['bad'] += 1
            return
        self._fake.advertise(obj)


async def _replay(fake: FakeBluez, path: str, loop_forever: bool) -> None:
    while True:
        with open(path) as fh:
            t0_file = t0_wall = None
            for line in fh:
                line = line.strip()
                if not line:
                    continue
                try:
                    obj = json.loads(line)
                except ValueError:
                    fake.counters['bad'] += 1
                    continue
                stamp = obj.get('stamp_ns') if isinstance(obj, dict) else None
                if isinstance(stamp, int):
                    if t0_file is None:
                        t0_file, t0_wall = stamp, time.monotonic()
                    delay = t0_wall + (stamp - t0_file) * 1e-9 - time.monotonic()
                    if delay > 0:
                        await asyncio.sleep(delay)
                fake.advertise(obj)
        if not loop_forever:
            return


async def _connect(address: str, timeout_s: float) -> MessageBus:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            if address == 'system':
                return await MessageBus(bus_type=BusType.SYSTEM).connect()
            return await MessageBus(bus_address=address).connect()
        except (OSError, ConnectionError, EOFError) as err:
            if time.monotonic() > deadline:
                raise SystemExit(f'fake_bluez: cannot connect to D-Bus {address}: {err}') from err
            await asyncio.sleep(0.1)


async def serve(args: argparse.Namespace) -> None:
    """Connect, own org.bluez, take advertisements until SIGINT/SIGTERM."""
    bus = await _connect(args.bus, args.connect_timeout_s)
    fake = FakeBluez(bus, args.adapter, args.device_timeout_s, powered=not args.powered_off)
    if not args.no_adapter:
        await fake.start()
    else:  # an org.bluez without controllers: bleak must report "no adapter"
        await bus.request_name(BLUEZ_NAME)
    loop = asyncio.get_running_loop()
    host, _, port = args.listen.rpartition(':')
    transport, _ = await loop.create_datagram_endpoint(
        lambda: _Intake(fake), local_addr=(host or '127.0.0.1', int(port)))
    if args.replay:
        fake.spawn(_replay(fake, args.replay, args.loop))
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    print(f'fake_bluez: {BLUEZ_NAME} on {args.bus}, listening on {args.listen}', flush=True)
    await stop.wait()
    transport.close()
    bus.disconnect()
    LOG.info('counters %s', fake.counters)


def spawn_bus(socket_path: str) -> tuple[subprocess.Popen, str]:
    """Start a private dbus-daemon on a unix socket; returns (process, bus address)."""
    address = f'unix:path={socket_path}'
    proc = subprocess.Popen(
        ['dbus-daemon', '--session', '--nofork', f'--address={address}', '--print-address=1'],
        stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    proc.stdout.readline()  # printed once the daemon listens
    return proc, address


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m ros_cw_safety.ble.fake_bluez``."""
    p = argparse.ArgumentParser(prog='fake_bluez', description=__doc__.split('\n\n')[0])
    p.add_argument('--bus', default=os.environ.get('DBUS_SYSTEM_BUS_ADDRESS'),
                   help='D-Bus address to serve on (default: $DBUS_SYSTEM_BUS_ADDRESS)')
    p.add_argument('--spawn-bus', metavar='SOCKET',
                   help='start a private dbus-daemon on this unix socket first')
    p.add_argument('--listen', default='127.0.0.1:47110',
                   help='UDP host:port of the advertisement datagrams')
    p.add_argument('--replay', help='JSON-lines file of advertisements to replay')
    p.add_argument('--loop', action='store_true', help='replay the file forever')
    p.add_argument('--adapter', default='hci0')
    p.add_argument('--device-timeout-s', type=float, default=30.0)
    p.add_argument('--connect-timeout-s', type=float, default=10.0)
    p.add_argument('--powered-off', action='store_true', help='start with the adapter off')
    p.add_argument('--no-adapter', action='store_true', help='own org.bluez with no adapter')
    p.add_argument('-v', '--verbose', action='store_true')
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format='[fake_bluez] %(message)s')
    daemon = None
    if args.spawn_bus:
        daemon, args.bus = spawn_bus(args.spawn_bus)
        print(f'DBUS_SYSTEM_BUS_ADDRESS={args.bus}', flush=True)
    if not args.bus:
        p.error('--bus (or $DBUS_SYSTEM_BUS_ADDRESS, or --spawn-bus) is required')
    try:
        asyncio.run(serve(args))
    finally:
        if daemon is not None:
            daemon.terminate()
            daemon.wait(5)
    return 0


if __name__ == '__main__':
    sys.exit(main())
