"""
Read rosbag2 bags (sqlite3 and MCAP) with ``rosbags``, salvaging damaged ones (no rclpy).

:func:`open_bag` returns a :class:`Bag` whatever the storage: topics with their types, embedded
message definitions and offered QoS, and :meth:`Bag.messages` yielding ``(topic, stamp_ns,
cdr_bytes)`` in storage order. A healthy bag is read through ``rosbags``' own reader. A bag it
refuses (a recorder that crashed: MCAP without summary or footer, a truncated sqlite3 file,
missing or broken metadata.yaml) is opened in *salvage* mode, which reads every intact record up
to the damage. Damage met while reading ends the stream early and is described in
:attr:`Bag.damage`, so a replay publishes everything before it and then says what happened.

:func:`make_typestore` gives a ``rosbags`` typestore for the bag: the Jazzy types, the types
embedded in the bag, and velodyne_msgs (which old bags such as storage version 5 do not embed).
"""

from __future__ import annotations

import os
import sqlite3
import struct
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

from ros_cw_safety.errors import BagCorruptError, BagNotFoundError
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
)
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import McapReader, decompress

VELODYNE_SCAN = 'velodyne_msgs/msg/VelodyneScan'
VELODYNE_PACKET = 'velodyne_msgs/msg/VelodynePacket'

# The standard ROS Velodyne driver's messages (ros-drivers/velodyne, also used by Autoware);
# registered when a bag does not embed them.
VELODYNE_MSGDEFS = {
    VELODYNE_PACKET: 'builtin_interfaces/Time stamp\nuint8[1206] data\n',
    VELODYNE_SCAN: 'std_msgs/Header header\nvelodyne_msgs/VelodynePacket[] packets\n',
}

_MCAP_MAGIC = b'\x89MCAP0\r\n'
_SQLITE_MAGIC = b'SQLite format 3\x00'
# Errors a storage backend raises on damaged data (apsw wraps sqlite, zstd/lz4 decompress).
_DAMAGE_ERRORS: tuple[type[BaseException], ...] = (
    ReaderError, sqlite3.DatabaseError, struct.error, EOFError, OSError, ValueError, TypeError,
    KeyError, IndexError,
)
try:
    import apsw

    _DAMAGE_ERRORS = (*_DAMAGE_ERRORS, apsw.Error)
except ImportError:  # pragma: no cover - rosbags depends on apsw
    apsw = None


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag."""

    name: str
    msgtype: str
    msgdef: MessageDefinition
    offered_qos: tuple[Qos, ...]
    message_count: int
    connections: tuple[Connection, ...] = field(repr=False, default=())


def _connection_qos(conn: Connection) -> list[Qos]:
    ext = conn.ext
    return list(ext.offered_qos_profiles) if isinstance(ext, ConnectionExtRosbag2) else []


def _topics_of(connections: Sequence[Connection]) -> dict[str, BagTopic]:
    by_topic: dict[str, list[Connection]] = {}
    for conn in connections:
        by_topic.setdefault(conn.topic, []).append(conn)
    topics = {}
    for name, conns in by_topic.items():
        msgdef = next((c.msgdef for c in conns if c.msgdef.format != MessageDefinitionFormat.NONE),
                      conns[0].msgdef)
        topics[name] = BagTopic(
            name=name,
            msgtype=conns[0].msgtype,
            msgdef=msgdef,
            offered_qos=tuple(q for c in conns for q in _connection_qos(c)),
            message_count=sum(c.msgcount for c in conns),
            connections=tuple(conns),
        )
    return topics


class Bag:
    """
    An open rosbag2 (use as a context manager, or call :meth:`close`).

    Attributes: ``path``; ``storage`` ('sqlite3' or 'mcap'); ``topics`` (name -> BagTopic);
    ``start_ns`` / ``end_ns`` (first and last message time, bag clock, int ns);
    ``message_count``; ``salvaged`` (True when opened in salvage mode, with the reason in
    ``salvage_reason``); ``damage`` (None, or what ended the last :meth:`messages` early).
    """

    def __init__(self, path: Path, storage: str, connections: Sequence[Connection],
                 start_ns: int, end_ns: int, message_count: int, sources: list[Any],
                 salvage_reason: str | None = None) -> None:
        self.path = path
        self.storage = storage
        self.topics = _topics_of(connections)
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.message_count = message_count
        self.salvaged = salvage_reason is not None
        self.salvage_reason = salvage_reason
        self.damage: str | None = None
        self._sources = sources

    @property
    def duration_s(self) -> float:
        """Time from the first to the last message, seconds."""
        return max(0, self.end_ns - self.start_ns) * 1e-9

    def messages(
        self,
        topics: Sequence[str] | None = None,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[tuple[str, int, bytes]]:
        """
        Yield ``(topic, stamp_ns, cdr_bytes)`` of ``topics`` (all when None) in [start, stop).

        Damage ends the iteration without raising; :attr:`damage` then says where and why.
        """
        self.damage = None
        wanted = set(self.topics if topics is None else topics)
        count = 0
        last_ns: int | None = None
        for source in self._sources:
            conns = [c for t in wanted if t in self.topics for c in self.topics[t].connections
                     if c.owner is source or isinstance(source, Reader)]
            if not conns:
                continue
            it = source.messages(conns, start_ns, stop_ns)
            while True:
                try:
                    conn, stamp, data = next(it)
                except StopIteration:
                    break
                except _DAMAGE_ERRORS as err:
                    where = ('before the first message' if last_ns is None else
                             f'{(last_ns - self.start_ns) * 1e-9:.3f} s into the bag')
                    self.damage = (f'{self.path}: damaged {where} after {count} messages '
                                   f'({type(err).__name__}: {err})')
                    return
                count += 1
                last_ns = stamp
                yield conn.topic, stamp, bytes(data)

    def close(self) -> None:
        """Close every storage file."""
        for source in self._sources:
            try:
                source.close()
            except Exception:  # noqa: BLE001 - closing a damaged file must not mask the cause
                pass
        self._sources = []

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def describe(self) -> str:
        """Multi-line summary like ``ros2 bag info``."""
        lines = [
            f'bag:       {self.path}',
            f'storage:   {self.storage}' + (' (salvaged: ' + str(self.salvage_reason) + ')'
                                            if self.salvaged else ''),
            f'duration:  {self.duration_s:.3f} s',
            f'start:     {self.start_ns} ns',
            f'messages:  {self.message_count}',
            'topics:',
        ]
        for t in sorted(self.topics.values(), key=lambda x: x.name):
            has_def = 'definition' if t.msgdef.format != MessageDefinitionFormat.NONE else 'no def'
            lines.append(f'  {t.name}  {t.msgtype}  {t.message_count} msgs  '
                         f'{len(t.offered_qos)} qos  {has_def}')
        return '\n'.join(lines)


# --- opening ---------------------------------------------------------------------------------
def open_bag(path: str | os.PathLike[str]) -> Bag:
    """
    Open a rosbag2 directory, or a single .mcap / .db3 file.

    Raises BagNotFoundError for a missing path, BagCorruptError when nothing is readable.
    """
    p = Path(path)
    if not p.exists():
        raise BagNotFoundError(f'{p}: no such bag (directory or .mcap/.db3 file)')
    try:
        reader = Reader(p)
        reader.open()
    except (FileNotFoundError, *_DAMAGE_ERRORS) as err:
        reason = str(err) or type(err).__name__
        return _salvage(p, reason)
    storage = _storage_name(p, reader)
    return Bag(p, storage, list(reader.connections), reader.start_time,
               max(reader.start_time, reader.end_time - 1), reader.message_count, [reader])


def _storage_name(p: Path, reader: Reader) -> str:
    st = reader.storage
    inner = getattr(st, 'storages', None) or [st]
    return 'mcap' if isinstance(inner[0], McapReader) else 'sqlite3'


def _storage_files(p: Path) -> list[Path]:
    """The bag's storage files in recording order (metadata.yaml first, else by name)."""
    if p.is_file():
        return [p]
    files: list[Path] = []
    meta = p / 'metadata.yaml'
    if meta.is_file():
        try:
            import yaml

            info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
            files = [p / Path(x).name for x in info['relative_file_paths']]
            files = [f for f in files if f.is_file()]
        except Exception:  # noqa: BLE001 - broken metadata: fall back to the files present
            files = []
    if not files:
        files = sorted([*p.glob('*.mcap'), *p.glob('*.db3')], key=_split_index)
    return files


def _split_index(f: Path) -> tuple[int, str]:
    stem = f.stem.rsplit('_', 1)
    return (int(stem[1]) if len(stem) == 2 and stem[1].isdigit() else 0, f.name)


def _salvage(p: Path, reason: str) -> Bag:
    files = _storage_files(p)
    if not files:
        raise BagNotFoundError(f'{p}: no rosbag2 storage file (.mcap or .db3) in it')
    sources: list[Any] = []
    problems: list[str] = []
    for f in files:
        with open(f, 'rb') as fh:
            head = fh.read(16)
        try:
            if head.startswith(_MCAP_MAGIC):
                src: Any = SalvageMcapReader(f)
            elif head.startswith(_SQLITE_MAGIC):
                src = SalvageSqliteReader(f)
            else:
                problems.append(f'{f.name}: neither MCAP nor sqlite3')
                continue
            src.open()
        except _DAMAGE_ERRORS as err:
            problems.append(f'{f.name}: {err}')
            continue
        sources.append(src)
    if not sources or not any(s.connections for s in sources):
        for s in sources:
            s.close()
        detail = '; '.join(problems) or 'no topics'
        raise BagCorruptError(f'{p}: corrupt bag, nothing readable ({reason}; {detail})')
    # Same topic in several split files: one connection per file, merged by topic.
    connections = [c for s in sources for c in s.connections]
    starts = [s.start_ns for s in sources if s.count]
    ends = [s.end_ns for s in sources if s.count]
    storage = 'mcap' if isinstance(sources[0], SalvageMcapReader) else 'sqlite3'
    note = reason + (f'; skipped {"; ".join(problems)}' if problems else '')
    return Bag(p, storage, connections, min(starts, default=0), max(ends, default=0),
               sum(s.count for s in sources), sources, salvage_reason=note)


# --- salvage readers ------------------------------------------------------------------------
class SalvageMcapReader(McapReader):
    """
    MCAP reader that also opens a file without footer or summary (a crashed recorder).

    Intact files go through rosbags' indexed path. Otherwise the data section is scanned
    record by record and ends before the first incomplete record or undecodable chunk; the
    messages before it are read with rosbags' unindexed scan.
    """

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.count = 0
        self.start_ns = 0
        self.end_ns = 0

    def _open(self) -> None:
        try:
            super()._open()
        except (ReaderError, AssertionError, struct.error, TypeError):
            self._reset()
            self._open_unfinished()
        md = self.metadata
        self.count = md.message_count
        self.start_ns = md.start_time if md.message_count else 0
        self.end_ns = md.end_time - 1 if md.message_count else 0
        self.connections = [c._replace(owner=self) for c in self.connections]

    def _reset(self) -> None:
        self.schemas.clear()
        self.channels.clear()
        self.chunks.clear()
        self.connections.clear()
        self.statistics = None

    def _open_unfinished(self) -> None:
        assert self.bio is not None
        bio = self.bio
        bio.seek(0)
        if bio.read(8) != _MCAP_MAGIC:
            raise ReaderError('File magic is invalid.')
        size = os.fstat(bio.fileno()).st_size
        pos = 8
        self.data_start = 0
        while pos + 9 <= size:
            bio.seek(pos)
            op_, length = struct.unpack('<BQ', bio.read(9))
            end = pos + 9 + length
            if end > size:
                break  # truncated record
            if op_ == 0x01 and self.data_start == 0:
                self.data_start = end
            elif op_ == 0x02 or op_ == 0x00:
                break  # footer, or zero padding of a preallocated file
            elif op_ == 0x06 and not self._chunk_ok(bio, length):
                break
            pos = end
        if self.data_start == 0:
            raise ReaderError('MCAP header record missing or truncated.')
        self.data_end = pos
        self.meta_scan()
        assert self.statistics is not None
        st = self.statistics
        self.connections = [
            x._replace(msgcount=st.channel_message_counts.get(x.id, 0)) for x in self.connections
        ]
        self.metadata = self.metadata._replace(
            duration=st.end_time - st.start_time + 1 if st.message_count else 0,
            start_time=st.start_time if st.message_count else 2**63 - 1,
            end_time=st.end_time + 1 if st.message_count else 0,
            message_count=st.message_count,
        )

    @staticmethod
    def _chunk_ok(bio: Any, length: int) -> bool:
        rec = bio.read(length)
        if len(rec) < 40:
            return False
        _, _, usize, crc, clen = struct.unpack_from('<QQQII', rec, 0)
        comp = rec[32:32 + clen].decode(errors='replace')
        (dsize,) = struct.unpack_from('<Q', rec, 32 + clen)
        data = rec[40 + clen:40 + clen + dsize]
        if len(data) != dsize:
            return False
        try:
            decompress(data, comp, usize, crc)
        except _DAMAGE_ERRORS:
            return False
        return True


class _PaddedVFS:
    """
    An apsw VFS that reads a truncated sqlite3 file as if zero-filled to its declared size.

    SQLite refuses a file shorter than its header's page count even for pages that survived;
    zero pages after the cut make only the rows stored there unreadable.
    """

    _lock = threading.Lock()
    _instance: Any = None

    @classmethod
    def name(cls) -> str:
        with cls._lock:
            if cls._instance is None:
                cls._instance = _make_padded_vfs()
        return 'cw_safety_padded'


def _make_padded_vfs() -> Any:
    class PaddedFile(apsw.VFSFile):
        def __init__(self, vfs: Any, name: Any, flags: list[int]) -> None:
            fname = name.filename() if hasattr(name, 'filename') else str(name)
            self._fh = open(fname, 'rb')  # noqa: SIM115 - closed in xClose
            real = os.fstat(self._fh.fileno()).st_size
            head = self._fh.read(100)
            declared = real
            if len(head) == 100 and head.startswith(_SQLITE_MAGIC):
                page = struct.unpack('>H', head[16:18])[0]
                page = 65536 if page == 1 else page
                declared = max(real, page * struct.unpack('>I', head[28:32])[0])
            self._size = declared

        def xRead(self, amount: int, offset: int) -> bytes:  # noqa: N802 - apsw API
            self._fh.seek(offset)
            data = self._fh.read(amount)
            return data + bytes(amount - len(data))

        def xFileSize(self) -> int:  # noqa: N802
            return self._size

        def xClose(self) -> None:  # noqa: N802
            self._fh.close()

        def xDeviceCharacteristics(self) -> int:  # noqa: N802
            return 0

        def xSectorSize(self) -> int:  # noqa: N802
            return 0

        def xFileControl(self, op: int, ptr: int) -> bool:  # noqa: N802
            return False

        def xCheckReservedLock(self) -> bool:  # noqa: N802
            return False

        def xLock(self, level: int) -> None:  # noqa: N802
            pass

        def xUnlock(self, level: int) -> None:  # noqa: N802
            pass

    class PaddedVFS(apsw.VFS):
        def __init__(self) -> None:
            super().__init__('cw_safety_padded', '')

        def xOpen(self, name: Any, flags: list[int]) -> Any:  # noqa: N802
            if name is None:
                return super().xOpen(name, flags)
            return PaddedFile(self, name, flags)

    return PaddedVFS()


class SalvageSqliteReader:
    """
    sqlite3 storage reader that yields rows in insertion order until the first damaged one.

    Insertion order is the recorder's arrival order, so no full-table sort (which would have
    to read the damaged pages first) is needed.
    """

    _BATCH = 64

    def __init__(self, path: Path) -> None:
        self.path = path
        self.connections: list[Connection] = []
        self.count = 0
        self.start_ns = 0
        self.end_ns = 0
        self._db: Any = None

    def open(self) -> None:
        """Open the file and index its readable rows (topics, counts, time span)."""
        self._db = apsw.Connection(
            f'file:{self.path}?immutable=1',
            flags=apsw.SQLITE_OPEN_READONLY | apsw.SQLITE_OPEN_URI,
            vfs=_PaddedVFS.name(),
        )
        cur = self._db.cursor()
        cols = {r[1] for r in cur.execute('PRAGMA table_info(topics)')}
        if 'name' not in cols:
            raise ReaderError('no topics table')
        qos_col = 'offered_qos_profiles' if 'offered_qos_profiles' in cols else "''"
        defs: dict[str, MessageDefinition] = {}
        if list(cur.execute("SELECT name FROM sqlite_master WHERE name='message_definitions'")):
            fmt = {'ros2msg': MessageDefinitionFormat.MSG, 'ros2idl': MessageDefinitionFormat.IDL}
            for name, enc, text in cur.execute(
                'SELECT topic_type, encoding, encoded_message_definition FROM message_definitions'
            ):
                if enc in fmt:
                    defs[name] = MessageDefinition(fmt[enc], text)
        rows = list(cur.execute(
            f'SELECT id, name, type, serialization_format, {qos_col} FROM topics ORDER BY id'))
        # Count and time span by walking the rows that can be read.
        counts: dict[int, int] = {}
        for _, topic_id, stamp, _ in self._rows(with_data=False):
            counts[topic_id] = counts.get(topic_id, 0) + 1
            self.start_ns = stamp if not self.count else min(self.start_ns, stamp)
            self.end_ns = max(self.end_ns, stamp)
            self.count += 1
        self.connections = [
            Connection(cid, name, typ,
                       defs.get(typ, MessageDefinition(MessageDefinitionFormat.NONE, '')), '',
                       counts.get(cid, 0),
                       ConnectionExtRosbag2(fmt_, parse_qos(qos or '')), self)
            for cid, name, typ, fmt_, qos in rows
        ]

    def _rows(self, with_data: bool) -> Iterator[tuple[int, int, int, bytes | None]]:
        """Rows in id order; at a damaged row: raise when reading data, else stop."""
        col = 'data' if with_data else 'NULL'
        query = f'SELECT id, topic_id, timestamp, {col} FROM messages'
        last = -1
        while True:
            try:
                batch = list(self._db.cursor().execute(
                    f'{query} WHERE id > ? ORDER BY id LIMIT {self._BATCH}', (last,)))
            except _DAMAGE_ERRORS:
                # One by one, so every readable row before the damaged one still comes out.
                for rid in range(last + 1, last + 1 + self._BATCH):
                    try:
                        row = self._db.cursor().execute(f'{query} WHERE id = ?',
                                                        (rid,)).fetchone()
                    except _DAMAGE_ERRORS:
                        if with_data:
                            raise
                        return
                    if row is not None:
                        yield row
                last += self._BATCH
                continue
            if not batch:
                return
            yield from batch
            last = batch[-1][0]

    def messages(self, connections: Sequence[Connection], start: int | None = None,
                 stop: int | None = None) -> Iterator[tuple[Connection, int, bytes]]:
        """Messages in insertion order; raises at the first damaged row."""
        cmap = {c.id: c for c in connections}
        for _, topic_id, stamp, data in self._rows(with_data=True):
            if topic_id in cmap and (start is None or stamp >= start) and (
                    stop is None or stamp < stop):
                yield cmap[topic_id], stamp, data

    def close(self) -> None:
        """Close the database."""
        if self._db is not None:
            self._db.close()
            self._db = None


# --- types -------------------------------------------------------------------------------------
def make_typestore(bag: Bag | None = None) -> Any:
    """
    A rosbags typestore with the Jazzy types, the bag's embedded types and velodyne_msgs.

    A bag's own definition wins over the built-in velodyne_msgs one (other driver versions).
    """
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for name, text in VELODYNE_MSGDEFS.items():
        types.update(get_types_from_msg(text, name))
    for topic in (bag.topics.values() if bag is not None else ()):
        md = topic.msgdef
        try:
            if md.format == MessageDefinitionFormat.MSG and md.data:
                types.update(get_types_from_msg(md.data, topic.msgtype))
            elif md.format == MessageDefinitionFormat.IDL and md.data:
                sep = '=' * 80 + '\n'
                parts = md.data.split(sep)[1:] if md.data.startswith(sep) else [md.data]
                for part in parts:
                    types.update(get_types_from_idl(part.split('\n', 1)[1]
                                                    if part.startswith('IDL: ') else part))
        except Exception:  # noqa: BLE001 - an unparsable embedded definition: keep built-ins
            continue
    new = {k: v for k, v in types.items() if k not in store.fielddefs}
    if new:
        store.register(new)
    return store
