"""
Packet sources behind one small interface: live UDP and pcap replay (no rclpy).

Public API::

    src = UdpSource(bind_address='0.0.0.0', port=2368, position_port=8308, sensor_ip='',
                    recv_buffer_bytes=8 << 20)
    src = PcapSource(path, rate=1.0, loop=False)      # rate 0: as fast as possible
    data, positions = src.read(timeout_s=0.05)   # blocks at most timeout_s
    data.payloads (N, 1206) uint8, data.stamps_ns (N,) int64, data.size_ok (N,) bool
    positions: list[Packet] (position packets, rare)
    src.stats()                            # counters (received, filtered, truncated, ...)
    src.finished                           # pcap: all packets handed over (and not looping)
    src.close()
    read_pcap(path) -> Iterator[Packet]    # Ethernet / 802.1Q / Linux SLL / raw IPv4, UDP

``read`` is called from the driver's worker thread (never the ROS executor). It waits for the
first packet, then takes everything the kernel has queued in one go: the data packets are
received straight into a preallocated (N, 1206) array (``recvmsg_into``, no Python object per
packet) and handed over as one batch. The batch's arrays are reused by the next ``read``.
UDP packets are stamped with the kernel receive time (SO_TIMESTAMPNS) when available, so
letting packets wait in the socket buffer between reads costs no timing accuracy; pcap packets
keep their capture timestamps (replayed at ``rate`` times the recorded speed; a loop adds the
recording's length to the stamps, so time keeps increasing).
"""

from __future__ import annotations

import select
import socket
import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Protocol

import numpy as np
from ros_cw_safety.errors import CwSafetyError
from ros_cw_safety.velodyne import vlp16

KIND_DATA = 'data'
KIND_POSITION = 'position'


class SourceError(CwSafetyError):
    """A source that cannot be opened (port in use, unreadable pcap)."""


@dataclass(frozen=True)
class Packet:
    """One UDP payload with its receive (or capture) time on the vehicle clock."""

    kind: str  # KIND_DATA | KIND_POSITION
    payload: bytes
    stamp_ns: int
    source_ip: str


@dataclass(frozen=True)
class DataBatch:
    """Data packets as arrays: payloads (N, 1206) uint8, stamps (N,) int64, size_ok (N,)."""

    payloads: np.ndarray
    stamps_ns: np.ndarray
    size_ok: np.ndarray

    @property
    def n(self) -> int:
        """Number of packets."""
        return int(self.stamps_ns.size)


def _empty_batch() -> DataBatch:
    return DataBatch(np.zeros((0, vlp16.DATA_PACKET_SIZE), np.uint8), np.zeros(0, np.int64),
                     np.zeros(0, bool))


class PacketSource(Protocol):
    """What the driver needs of an input."""

    finished: bool

    def read(self, timeout_s: float) -> tuple[DataBatch, list[Packet]]:
        """Packets available now, waiting at most ``timeout_s`` for the first one."""

    def stats(self) -> dict[str, int]:
        """Counters of the source."""

    def close(self) -> None:
        """Release the socket or file."""


_SO_TIMESTAMPNS = getattr(socket, 'SO_TIMESTAMPNS', 35)
_TIMESPEC = struct.Struct('qq')
_MSG_TRUNC = int(socket.MSG_TRUNC)  # a plain int: IntFlag's & is slow, once per packet


class UdpSource:
    """Live VLP-16: data and position ports, source-IP filter, large receive buffer."""

    def __init__(self, bind_address: str = '0.0.0.0', port: int = vlp16.DATA_PORT,
                 position_port: int = vlp16.POSITION_PORT, sensor_ip: str = '',
                 recv_buffer_bytes: int = 8 << 20, batch_packets: int = 4096) -> None:
        self.sensor_ip = sensor_ip
        self.finished = False
        self.counters = {'received': 0, 'filtered': 0, 'truncated': 0}
        self.granted_buffer_bytes = 0
        self.kernel_timestamps = False
        self._data: socket.socket | None = None
        self._position: socket.socket | None = None
        # one read takes at most this many data packets (2.7 s at the dual-return rate);
        # the rest waits in the kernel for the next read
        self._buf = np.zeros((batch_packets, vlp16.DATA_PACKET_SIZE), np.uint8)
        self._rows = [memoryview(row) for row in self._buf]
        self._stamps = np.zeros(batch_packets, np.int64)
        self._size_ok = np.zeros(batch_packets, bool)
        ports = [(port, KIND_DATA)]
        if position_port > 0:
            ports.append((position_port, KIND_POSITION))
        opened = 0
        try:
            for p, kind in ports:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(recv_buffer_bytes))
                try:
                    s.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
                    self.kernel_timestamps = True
                except OSError:
                    self.kernel_timestamps = False
                if kind == KIND_DATA:
                    self._data = s
                else:
                    self._position = s
                s.bind((bind_address, p))
                opened += 1
                s.setblocking(False)
                if kind == KIND_DATA:
                    # Linux reports twice the usable size it granted (bookkeeping included)
                    self.granted_buffer_bytes = s.getsockopt(socket.SOL_SOCKET,
                                                             socket.SO_RCVBUF)
        except OSError as err:
            self.close()
            msg = f'cannot bind UDP {bind_address}:{ports[opened][0]}: {err}'
            raise SourceError(msg) from err
        self._socks = [x for x in (self._data, self._position) if x is not None]
        self._anc = socket.CMSG_SPACE(_TIMESPEC.size)

    def read(self, timeout_s: float) -> tuple[DataBatch, list[Packet]]:
        """Wait at most ``timeout_s`` for a packet, then take all that are queued."""
        try:
            ready, _, _ = select.select(self._socks, [], [], timeout_s)
        except (OSError, ValueError):  # closed meanwhile
            return _empty_batch(), []
        positions = self._read_positions() if self._position in ready else []
        if self._data not in ready:
            return _empty_batch(), positions
        n = self._read_data()
        return DataBatch(self._buf[:n], self._stamps[:n], self._size_ok[:n]), positions

    def _read_data(self) -> int:
        sock, rows, anc, ip = self._data, self._rows, self._anc, self.sensor_ip
        stamps, size_ok = self._stamps, self._size_ok
        size, trunc = vlp16.DATA_PACKET_SIZE, _MSG_TRUNC
        n = filtered = truncated = received = 0
        cap = len(rows)
        while n < cap:
            try:
                nbytes, ancdata, flags, addr = sock.recvmsg_into((rows[n],), anc)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # closed meanwhile
                break
            received += 1
            if ip and addr[0] != ip:
                filtered += 1
                continue
            stamps[n] = _kernel_stamp(ancdata)
            ok = nbytes == size and not flags & trunc
            size_ok[n] = ok
            if not ok:
                if flags & trunc:
                    truncated += 1
                rows[n][nbytes:] = bytes(size - nbytes)  # a short one decodes as malformed
            n += 1
        self.counters['received'] += received
        self.counters['filtered'] += filtered
        self.counters['truncated'] += truncated
        return n

    def _read_positions(self) -> list[Packet]:
        out = []
        for _ in range(64):
            try:
                data, ancdata, _flags, addr = self._position.recvmsg(2048, self._anc)
            except (BlockingIOError, InterruptedError, OSError):
                break
            if self.sensor_ip and addr[0] != self.sensor_ip:
                self.counters['filtered'] += 1
                continue
            out.append(Packet(KIND_POSITION, data, _kernel_stamp(ancdata), addr[0]))
        return out

    def stats(self) -> dict[str, int]:
        """Counters of the source."""
        return dict(self.counters)

    def close(self) -> None:
        """Close the sockets."""
        for s in (self._data, self._position):
            if s is not None:
                s.close()


def _kernel_stamp(ancdata: list) -> int:
    """The SO_TIMESTAMPNS receive time of a packet, ns (now when the kernel gave none)."""
    for level, ctype, cdata in ancdata:
        if level == socket.SOL_SOCKET and ctype == _SO_TIMESTAMPNS and \
                len(cdata) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack_from(cdata)
            return sec * 1_000_000_000 + nsec
    return time.time_ns()


# --- pcap -------------------------------------------------------------------------------------
_PCAP_MAGIC = {
    b'\xd4\xc3\xb2\xa1': ('<', 1000),  # microsecond timestamps, little endian
    b'\xa1\xb2\xc3\xd4': ('>', 1000),
    b'\x4d\x3c\xb2\xa1': ('<', 1),  # nanosecond timestamps
    b'\xa1\xb2\x3c\x4d': ('>', 1),
}
_LINK_NULL, _LINK_ETHERNET, _LINK_RAW, _LINK_SLL, _LINK_SLL2 = 0, 1, 101, 113, 276


def _ip_payload(link: int, frame: bytes) -> tuple[bytes, int] | None:
    """(IPv4 packet, its offset) inside one captured frame, None for anything else."""
    if link == _LINK_ETHERNET:
        off, ethertype = 14, int.from_bytes(frame[12:14], 'big') if len(frame) >= 14 else 0
        while ethertype in (0x8100, 0x88A8) and len(frame) >= off + 4:  # VLAN tags
            ethertype = int.from_bytes(frame[off + 2:off + 4], 'big')
            off += 4
        return (frame, off) if ethertype == 0x0800 else None
    if link == _LINK_SLL:
        return (frame, 16) if frame[14:16] == b'\x08\x00' else None
    if link == _LINK_SLL2:
        return (frame, 20) if frame[0:2] == b'\x08\x00' else None
    if link == _LINK_NULL:
        return (frame, 4) if frame[:4] in (b'\x02\x00\x00\x00', b'\x00\x00\x00\x02') else None
    if link == _LINK_RAW:
        return frame, 0
    return None


def _udp(frame: bytes, off: int) -> tuple[str, int, bytes] | None:
    """(source IP, destination port, payload) of an unfragmented IPv4/UDP packet."""
    if len(frame) < off + 20 or frame[off] >> 4 != 4:
        return None
    ihl = (frame[off] & 0x0F) * 4
    if frame[off + 9] != 17:
        return None
    frag = int.from_bytes(frame[off + 6:off + 8], 'big')
    if frag & 0x3FFF:  # a fragment (VLP-16 packets fit one frame)
        return None
    u = off + ihl
    if len(frame) < u + 8:
        return None
    dport = int.from_bytes(frame[u + 2:u + 4], 'big')
    ulen = int.from_bytes(frame[u + 4:u + 6], 'big')
    payload = frame[u + 8:u + max(8, ulen)]
    src = '.'.join(str(b) for b in frame[off + 12:off + 16])
    return src, dport, payload


def read_pcap(path: str | Path, data_port: int = vlp16.DATA_PORT,
              position_port: int = vlp16.POSITION_PORT) -> Iterator[Packet]:
    """Yield the VLP-16 data and position packets of a classic pcap file, in file order."""
    path = Path(path)
    try:
        fh = open(path, 'rb')  # noqa: SIM115 - closed in finally
    except OSError as err:
        msg = f'{path}: cannot open pcap ({err.strerror})'
        raise SourceError(msg) from err
    try:
        head = fh.read(24)
        if head[:4] == b'\x0a\x0d\x0d\x0a':
            msg = f'{path}: pcapng is not supported; convert with "editcap -F pcap"'
            raise SourceError(msg)
        if len(head) < 24 or head[:4] not in _PCAP_MAGIC:
            msg = f'{path}: not a pcap file'
            raise SourceError(msg)
        endian, ns_per_unit = _PCAP_MAGIC[head[:4]]
        link = struct.unpack(endian + 'I', head[20:24])[0] & 0x0FFFFFFF
        rec = struct.Struct(endian + 'IIII')
        while True:
            h = fh.read(16)
            if len(h) < 16:
                return  # end of file (or a truncated record header: stop there)
            sec, frac, incl, _orig = rec.unpack(h)
            frame = fh.read(incl)
            if len(frame) < incl:
                return
            ip = _ip_payload(link, frame)
            if ip is None:
                continue
            udp = _udp(*ip)
            if udp is None:
                continue
            src, dport, payload = udp
            if dport == data_port:
                kind = KIND_DATA
            elif dport == position_port:
                kind = KIND_POSITION
            else:
                continue
            yield Packet(kind, payload, sec * 1_000_000_000 + frac * ns_per_unit, src)
    finally:
        fh.close()


class PcapSource:
    """Replay of a pcap at ``rate`` times the recorded speed (0: as fast as possible)."""

    def __init__(self, path: str | Path, rate: float = 1.0, loop: bool = False,
                 data_port: int = vlp16.DATA_PORT, position_port: int = vlp16.POSITION_PORT,
                 batch_packets: int = 1024) -> None:
        from ros_cw_safety.velodyne.decoder import pack_payloads

        self.path = Path(path)
        self.rate = float(rate)
        self.loop = bool(loop)
        self.finished = False
        self.counters = {'received': 0, 'loops': 0}
        self._batch = batch_packets
        self._stop = threading.Event()
        # Read it all now: a missing or corrupt file is a start-up error, not a silent thread.
        packets = list(read_pcap(self.path, data_port, position_port))
        if not packets:
            msg = f'{self.path}: no VLP-16 packets (UDP ports {data_port}/{position_port})'
            raise SourceError(msg)
        data = [p for p in packets if p.kind == KIND_DATA]
        self._payloads, self._size_ok = pack_payloads([p.payload for p in data])
        self._stamps = np.array([p.stamp_ns for p in data], np.int64)
        self._positions = [p for p in packets if p.kind == KIND_POSITION]
        # replay pacing follows capture time, kept non-decreasing (a capture may step back)
        self._due = np.maximum.accumulate(self._stamps) if self._stamps.size else self._stamps
        self._pos_due = np.maximum.accumulate(np.array(
            [p.stamp_ns for p in self._positions], np.int64)) if self._positions else \
            np.zeros(0, np.int64)
        t_first = packets[0].stamp_ns
        t_last = max(p.stamp_ns for p in packets)
        self._t_first = t_first
        self._length_ns = max(t_last - t_first, 0) + int(vlp16.PACKET_DURATION_SINGLE_S * 1e9)
        self._shift = 0
        self._next = 0  # next data packet
        self._next_pos = 0
        self._wall0: int | None = None

    def read(self, timeout_s: float) -> tuple[DataBatch, list[Packet]]:
        """The packets due by now (at ``rate``), waiting at most ``timeout_s`` for one."""
        if self.finished or self._stop.is_set():
            self._stop.wait(timeout_s)
            return _empty_batch(), []
        if self._next >= self._stamps.size and self._next_pos >= len(self._positions):
            if not self.loop:
                self.finished = True
                return _empty_batch(), []
            self._shift += self._length_ns
            self._next = self._next_pos = 0
            self._wall0 = None
            self.counters['loops'] += 1
        if self._wall0 is None:
            self._wall0 = time.monotonic_ns()
        if self.rate > 0:
            # recording time that is due now, relative to the first packet of this pass
            elapsed = (time.monotonic_ns() - self._wall0) * self.rate
            due = self._t_first + elapsed
            nxt = min(self._due[self._next] if self._next < self._due.size else 2**62,
                      self._pos_due[self._next_pos]
                      if self._next_pos < len(self._positions) else 2**62)
            if nxt > due:
                wait = min(timeout_s, (nxt - due) / self.rate * 1e-9)
                self._stop.wait(wait)
                elapsed = (time.monotonic_ns() - self._wall0) * self.rate
                due = self._t_first + elapsed
            stop = int(np.searchsorted(self._due, due, side='right'))
            stop_pos = int(np.searchsorted(self._pos_due, due, side='right'))
        else:
            stop = self._stamps.size
            stop_pos = len(self._positions)
        stop = min(stop, self._next + self._batch)
        sl = slice(self._next, max(stop, self._next))
        self._next = sl.stop
        positions = [Packet(p.kind, p.payload, p.stamp_ns + self._shift, p.source_ip)
                     for p in self._positions[self._next_pos:stop_pos]]
        self._next_pos = max(stop_pos, self._next_pos)
        data = DataBatch(self._payloads[sl], self._stamps[sl] + self._shift, self._size_ok[sl])
        self.counters['received'] += data.n + len(positions)
        return data, positions

    def stats(self) -> dict[str, int]:
        """Counters of the source."""
        return dict(self.counters)

    def close(self) -> None:
        """Stop waiting."""
        self._stop.set()
