"""
Sinks of the simulator's streams: UDP (VLP-16 packets, iBeacon JSON), pcap, rosbag2, JSON lines.

No ROS here: rosbag2 is written with ``rosbags`` (velodyne_msgs/msg/VelodyneScan registered
from its message definition, as the standard Velodyne driver and Autoware record it).
"""

from __future__ import annotations

import json
import socket
import struct
from pathlib import Path
from typing import IO

import numpy as np
from ros_cw_safety.contract import FRAME_SENSOR
from ros_cw_safety.errors import CwSafetyError
from ros_cw_safety.velodyne import vlp16

SENSOR_MAC = bytes.fromhex('607688000001')  # Velodyne's OUI
BROADCAST_MAC = b'\xff' * 6
SENSOR_IP = vlp16.DEFAULT_SENSOR_IP
BROADCAST_IP = '255.255.255.255'
VELODYNE_SCAN_MSG = 'std_msgs/Header header\nvelodyne_msgs/VelodynePacket[] packets\n'
VELODYNE_PACKET_MSG = 'builtin_interfaces/Time stamp\nuint8[1206] data\n'
SCAN_TYPE = 'velodyne_msgs/msg/VelodyneScan'
PACKET_TYPE = 'velodyne_msgs/msg/VelodynePacket'


class OutputError(CwSafetyError):
    """An output the simulator cannot open or write (bad address, unwritable path)."""


def parse_hostport(text: str, default_port: int | None = None) -> tuple[str, int]:
    """'HOST:PORT' (or 'HOST' with a default port) -> (host, port)."""
    host, sep, port = text.rpartition(':')
    if not sep:
        host, port = text, str(default_port or '')
    try:
        p = int(port)
    except ValueError as err:
        raise OutputError(f'bad address {text!r}: expected HOST:PORT') from err
    if not 0 < p < 65536:
        raise OutputError(f'bad address {text!r}: port out of range')
    return host or '127.0.0.1', p


class UdpSink:
    """Datagrams to one host:port (VLP-16 packets or beacon JSON)."""

    def __init__(self, address: str, default_port: int | None = None) -> None:
        self.address = parse_hostport(address, default_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if self.address[0].endswith('.255'):
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)
        self.sent = 0
        self.errors = 0

    def send(self, data: bytes) -> None:
        """Send one datagram; a refused/unreachable peer is counted, never fatal."""
        try:
            self.sock.sendto(data, self.address)
            self.sent += 1
        except OSError:
            self.errors += 1

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


def _ip_checksum(header: bytes) -> int:
    s = sum(struct.unpack('!10H', header))
    s = (s >> 16) + (s & 0xFFFF)
    s += s >> 16
    return ~s & 0xFFFF


def frame_header(payload_len: int, src_port: int = vlp16.DATA_PORT,
                 dst_port: int = vlp16.DATA_PORT) -> bytes:
    """Ethernet + IPv4 + UDP headers (42 bytes) of a VLP-16 broadcast datagram."""
    eth = BROADCAST_MAC + SENSOR_MAC + b'\x08\x00'
    total = 20 + 8 + payload_len
    ip = struct.pack('!BBHHHBBH4s4s', 0x45, 0, total, 0, 0x4000, 64, 17, 0,
                     socket.inet_aton(SENSOR_IP), socket.inet_aton(BROADCAST_IP))
    ip = ip[:10] + struct.pack('!H', _ip_checksum(ip)) + ip[12:]
    udp = struct.pack('!HHHH', src_port, dst_port, 8 + payload_len, 0)
    return eth + ip + udp


class PcapSink:
    """Classic pcap (Ethernet link type), microsecond capture timestamps = host send times."""

    def __init__(self, path: str | Path) -> None:
        try:
            self.fh: IO[bytes] = open(path, 'wb')
        except OSError as err:
            raise OutputError(f'cannot write pcap {path}: {err.strerror}') from err
        self.fh.write(struct.pack('<IHHiIII', 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1))
        self.header = np.frombuffer(frame_header(vlp16.DATA_PACKET_SIZE), np.uint8)
        self.count = 0

    def write(self, packets: np.ndarray, capture_ns: np.ndarray) -> None:
        """Append packets (P, 1206) uint8 captured at host times ``capture_ns`` (P,)."""
        n = len(packets)
        if n == 0:
            return
        frame_len = len(self.header) + vlp16.DATA_PACKET_SIZE
        rec = np.zeros((n, 16 + frame_len), np.uint8)
        us = np.asarray(capture_ns, np.int64) // 1000
        hdr = np.stack([us // 1_000_000, us % 1_000_000, np.full(n, frame_len),
                        np.full(n, frame_len)], axis=1).astype('<u4')
        rec[:, :16] = hdr.view(np.uint8).reshape(n, 16)
        rec[:, 16:16 + len(self.header)] = self.header
        rec[:, 16 + len(self.header):] = packets
        self.fh.write(rec.tobytes())
        self.count += n

    def close(self) -> None:
        """Close the file."""
        self.fh.close()


def velodyne_typestore():
    """A rosbags Jazzy typestore with velodyne_msgs/VelodyneScan and VelodynePacket."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    types.update(get_types_from_msg(VELODYNE_SCAN_MSG, SCAN_TYPE))
    types.update(get_types_from_msg(VELODYNE_PACKET_MSG, PACKET_TYPE))
    ts.register(types)
    return ts


class BagSink:
    """rosbag2 with topic /velodyne_packets, one VelodyneScan per revolution."""

    def __init__(self, path: str | Path, topic: str = '/velodyne_packets') -> None:
        from rosbags.rosbag2 import Writer

        self.ts = velodyne_typestore()
        p = Path(path)
        if p.exists():
            raise OutputError(f'bag {p} already exists (rosbag2 writes a new directory)')
        try:
            self.writer = Writer(p, version=8)
            self.writer.open()
        except Exception as err:  # noqa: BLE001 - rosbags raises several types
            raise OutputError(f'cannot create bag {p}: {err}') from err
        self.conn = self.writer.add_connection(topic, SCAN_TYPE, typestore=self.ts)
        T = self.ts.types
        self._scan, self._pkt = T[SCAN_TYPE], T[PACKET_TYPE]
        self._hdr, self._time = T['std_msgs/msg/Header'], T['builtin_interfaces/msg/Time']
        self.count = 0

    def _stamp(self, ns: int):
        return self._time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))

    def write(self, packets: np.ndarray, stamps_ns: np.ndarray, receive_ns: int) -> None:
        """One scan message: packet stamps = first-firing host times, header = the first's."""
        if len(packets) == 0:
            return
        pk = [self._pkt(stamp=self._stamp(int(s)), data=np.array(p, np.uint8))
              for p, s in zip(packets, stamps_ns, strict=True)]
        msg = self._scan(header=self._hdr(stamp=self._stamp(int(stamps_ns[0])),
                                          frame_id=FRAME_SENSOR), packets=pk)
        self.writer.write(self.conn, int(receive_ns), self.ts.serialize_cdr(msg, SCAN_TYPE))
        self.count += 1

    def close(self) -> None:
        """Finish the bag (writes metadata.yaml)."""
        self.writer.close()


class JsonLinesSink:
    """A JSON-lines file (beacon advertisements)."""

    def __init__(self, path: str | Path) -> None:
        try:
            self.fh = open(path, 'w', encoding='utf-8')
        except OSError as err:
            raise OutputError(f'cannot write {path}: {err.strerror}') from err

    def write(self, obj: dict) -> None:
        """Append one object."""
        self.fh.write(json.dumps(obj, separators=(',', ':')) + '\n')

    def close(self) -> None:
        """Close the file."""
        self.fh.close()
