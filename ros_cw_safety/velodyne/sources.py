"""
Packet sources behind one small interface: live UDP and pcap replay (no rclpy).

Public API::

    src = UdpSource(bind_address='0.0.0.0', port=2368, position_port=8308, sensor_ip='',
                    recv_buffer_bytes=8 << 20)
    src = PcapSource(path, rate=1.0, loop=False)      # rate 0: as fast as possible
    src.start()
    packets = src.poll(max_packets=4096)   # never blocks: list[Packet]
    src.stats()                            # counters (received, filtered, queue drops, ...)
    src.finished                           # pcap: all packets handed over (and not looping)
    src.close()
    read_pcap(path) -> Iterator[Packet]    # Ethernet / 802.1Q / Linux SLL / raw IPv4, UDP

Each source runs its reader in a daemon thread that hands packets to the consumer through a
bounded deque, so the ROS executor never blocks on a socket or a file. UDP packets are stamped
with the kernel receive time (SO_TIMESTAMPNS) when available; pcap packets keep their capture
timestamps (replayed at ``rate`` times the recorded speed; a loop adds the recording's length
to the stamps, so time keeps increasing).
"""

from __future__ import annotations

import collections
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Protocol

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


class PacketSource(Protocol):
    """What the driver needs of an input."""

    finished: bool

    def start(self) -> None:
        """Start the reader thread."""

    def poll(self, max_packets: int = 4096) -> list[Packet]:
        """Packets received since the last call (never blocks)."""

    def stats(self) -> dict[str, int]:
        """Counters of the source."""

    def close(self) -> None:
        """Stop the reader and release the socket or file."""


class _QueuedSource:
    """The queue shared by the sources: the reader thread appends, poll() drains."""

    def __init__(self, queue_packets: int) -> None:
        self._queue: collections.deque[Packet] = collections.deque()
        self._max = queue_packets
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.finished = False
        self.counters = {'received': 0, 'queue_drops': 0}

    def _put(self, pkt: Packet) -> None:
        if len(self._queue) >= self._max:
            self._queue.popleft()  # keep the newest: a stale backlog is worth less
            self.counters['queue_drops'] += 1
        self._queue.append(pkt)
        self.counters['received'] += 1

    def poll(self, max_packets: int = 4096) -> list[Packet]:
        out = []
        q = self._queue
        try:
            for _ in range(max_packets):
                out.append(q.popleft())
        except IndexError:
            pass
        return out

    def stats(self) -> dict[str, int]:
        return dict(self.counters, queued=len(self._queue))

    def _start_thread(self, target: object, name: str) -> None:
        self._thread = threading.Thread(target=target, name=name, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


_SO_TIMESTAMPNS = getattr(socket, 'SO_TIMESTAMPNS', 35)


class UdpSource(_QueuedSource):
    """Live VLP-16: data and position ports, source-IP filter, large receive buffer."""

    def __init__(self, bind_address: str = '0.0.0.0', port: int = vlp16.DATA_PORT,
                 position_port: int = vlp16.POSITION_PORT, sensor_ip: str = '',
                 recv_buffer_bytes: int = 8 << 20, queue_packets: int = 20000) -> None:
        super().__init__(queue_packets)
        self.sensor_ip = sensor_ip
        self.counters.update(filtered=0, truncated=0)
        self._socks: dict[socket.socket, str] = {}
        self.granted_buffer_bytes = 0
        self.kernel_timestamps = False
        ports = [(port, KIND_DATA)]
        if position_port > 0:
            ports.append((position_port, KIND_POSITION))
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
                s.bind((bind_address, p))
                s.setblocking(False)
                self._socks[s] = kind
                if kind == KIND_DATA:
                    # Linux reports twice the usable size it granted (bookkeeping included)
                    self.granted_buffer_bytes = s.getsockopt(socket.SOL_SOCKET,
                                                             socket.SO_RCVBUF)
        except OSError as err:
            self._close_socks()
            msg = f'cannot bind UDP {bind_address}:{ports[len(self._socks)][0]}: {err}'
            raise SourceError(msg) from err

    def start(self) -> None:
        """Start the reader thread."""
        self._start_thread(self._run, 'vlp16-udp-reader')

    def _run(self) -> None:
        socks = list(self._socks)
        anc = socket.CMSG_SPACE(16)
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select(socks, [], [], 0.1)
            except (OSError, ValueError):
                return
            for s in ready:
                kind = self._socks[s]
                for _ in range(256):  # drain what is there, then select again
                    try:
                        data, ancdata, flags, addr = s.recvmsg(2048, anc)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        return
                    stamp = 0
                    for level, ctype, cdata in ancdata:
                        if level == socket.SOL_SOCKET and ctype == _SO_TIMESTAMPNS and \
                                len(cdata) >= 16:
                            sec, nsec = struct.unpack('qq', cdata[:16])
                            stamp = sec * 1_000_000_000 + nsec
                    if not stamp:
                        stamp = time.time_ns()
                    if flags & socket.MSG_TRUNC:
                        self.counters['truncated'] += 1
                    if self.sensor_ip and addr[0] != self.sensor_ip:
                        self.counters['filtered'] += 1
                        continue
                    self._put(Packet(kind, data, stamp, addr[0]))

    def _close_socks(self) -> None:
        for s in self._socks:
            s.close()
        self._socks = {}

    def close(self) -> None:
        """Stop the reader and close the sockets."""
        super().close()
        self._close_socks()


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


class PcapSource(_QueuedSource):
    """Replay of a pcap at ``rate`` times the recorded speed (0: as fast as possible)."""

    def __init__(self, path: str | Path, rate: float = 1.0, loop: bool = False,
                 data_port: int = vlp16.DATA_PORT, position_port: int = vlp16.POSITION_PORT,
                 queue_packets: int = 20000) -> None:
        super().__init__(queue_packets)
        self.path = Path(path)
        self.rate = float(rate)
        self.loop = bool(loop)
        self.counters.update(loops=0)
        # Read it all now: a missing or corrupt file is a start-up error, not a silent thread.
        self._packets = list(read_pcap(self.path, data_port, position_port))
        if not self._packets:
            msg = f'{self.path}: no VLP-16 packets (UDP ports {data_port}/{position_port})'
            raise SourceError(msg)

    def start(self) -> None:
        """Start the replay thread."""
        self._start_thread(self._run, 'vlp16-pcap-reader')

    def _run(self) -> None:
        pkts = self._packets
        t_first, t_last = pkts[0].stamp_ns, pkts[-1].stamp_ns
        length_ns = max(t_last - t_first, 0) + int(vlp16.PACKET_DURATION_SINGLE_S * 1e9)
        shift = 0
        while not self._stop.is_set():
            wall0 = time.monotonic_ns()
            for pkt in pkts:
                if self._stop.is_set():
                    return
                if self.rate > 0:
                    due = wall0 + int((pkt.stamp_ns - t_first) / self.rate)
                    wait = (due - time.monotonic_ns()) * 1e-9
                    if wait > 0:
                        self._stop.wait(wait)
                else:
                    while len(self._queue) >= self._max and not self._stop.is_set():
                        self._stop.wait(0.001)  # as fast as possible, but lose nothing
                self._put(Packet(pkt.kind, pkt.payload, pkt.stamp_ns + shift, pkt.source_ip))
            if not self.loop:
                break
            shift += length_ns
            self.counters['loops'] += 1
        self.finished = True
