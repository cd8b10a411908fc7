"""Helpers of the BLE tests: a private dbus-daemon, the fake BlueZ, advertisement datagrams."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

from ros_cw_safety.ble.ibeacon import encode_ibeacon
from ros_harness import NodeProcess, wait_until

UUID = '6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01'  # config/workers.yaml


def free_udp_port() -> int:
    """A UDP port nobody listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class PrivateBus:
    """A dbus-daemon on a unix socket under tmp_path (stands in for the system bus)."""

    def __init__(self, tmp_path: Path) -> None:
        self.socket = tmp_path / 'bus.sock'
        self.address = f'unix:path={self.socket}'
        self.proc = subprocess.Popen(
            ['dbus-daemon', '--session', '--nofork', f'--address={self.address}',
             '--print-address=1'], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL, text=True)
        assert self.proc.stdout is not None
        self.proc.stdout.readline()

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(5)


def start_fake(bus: PrivateBus, port: int, env: dict, tmp_path: Path, *args: str,
               name: str = 'fake_bluez') -> NodeProcess:
    """The fake org.bluez as a real process; returns once it owns the name."""
    proc = NodeProcess([sys.executable, '-m', 'ros_cw_safety.ble.fake_bluez', '--bus',
                        bus.address, '--listen', f'127.0.0.1:{port}', *args],
                       env, tmp_path / f'{name}.log', name=name)
    wait_until(lambda: 'listening on' in proc.output() or not proc.alive(), 10.0,
               'the fake BlueZ to start')
    assert proc.alive(), proc.output()
    return proc


class Beacons:
    """Sends advertisement datagrams the way the simulator does."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, minor: int, rssi: int, *, major: int = 100, uuid: str = UUID,
             power: int = -63, address: str | None = None) -> int:
        stamp = time.time_ns()
        payload = encode_ibeacon(uuid, major, minor, power)
        self.send_raw({'stamp_ns': stamp, 'address': address or f'C0:FF:EE:00:{major % 256:02X}:'
                       f'{minor % 256:02X}', 'rssi': rssi, 'tx_power': power,
                       'manufacturer_data': {'76': payload.hex()}})
        return stamp

    def send_raw(self, obj: dict) -> None:
        self.sock.sendto(json.dumps(obj).encode(), ('127.0.0.1', self.port))

    def close(self) -> None:
        self.sock.close()
