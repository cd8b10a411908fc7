"""
Write rosbag2 MCAP bags with split by size or duration (pure: ``rosbags``, no rclpy).

A bag is a directory ``NAME/`` holding ``NAME_0.mcap``, ``NAME_1.mcap``, ... and
``metadata.yaml`` (version 9, as Jazzy's rosbag2 writes). Every file is self-contained: it
carries the schema (the full ros2msg definition, so any rosbag2 / MCAP tool can decode it) and
channel of every topic, with the offered QoS profiles in the channel metadata.

metadata.yaml is rewritten at each split, so a recorder that dies leaves a bag whose finished
files are intact and whose last file the salvage reader (:mod:`ros_cw_safety.bag.reader`) reads
up to the last complete chunk.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from ros_cw_safety.errors import BagError
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
)
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter

METADATA_VERSION = 9


@dataclass
class _FileStats:
    path: Path
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    count: int = 0


@dataclass
class TopicStats:
    """Per-topic counters of a recording."""

    name: str
    msgtype: str
    written: int = 0
    bytes: int = 0


class _FileDest:
    """Lets rosbags' McapWriter (which names its file after a directory) write ``path``."""

    def __init__(self, path: Path) -> None:
        self.name = path.stem
        self._path = path

    def __truediv__(self, _: str) -> Path:
        return self._path


@dataclass
class SplitPolicy:
    """When to start a new storage file; 0 disables a limit."""

    max_bytes: int = 0
    max_duration_s: float = 0.0

    def __post_init__(self) -> None:
        if self.max_bytes < 0:
            raise BagError(f'split size must be >= 0 bytes, got {self.max_bytes}')
        if self.max_duration_s < 0:
            raise BagError(f'split duration must be >= 0 s, got {self.max_duration_s}')

    def should_split(self, file_bytes: int, file_start_ns: int | None, stamp_ns: int) -> bool:
        """True when a message at ``stamp_ns`` must go to a new file."""
        if file_start_ns is None:
            return False  # never split an empty file
        if self.max_bytes and file_bytes >= self.max_bytes:
            return True
        return bool(self.max_duration_s
                    and (stamp_ns - file_start_ns) >= self.max_duration_s * 1e9)


@dataclass
class _Topic:
    conn: Connection
    stats: TopicStats
    offered_qos: list[Qos] = field(default_factory=list)


class BagWriter:
    """
    Writer of one rosbag2 MCAP bag directory.

    ``add_topic`` returns a handle for ``write(handle, stamp_ns, cdr_bytes)``. Message
    definitions come from ``typestore`` (``rosbags.typesys``) unless given as ``msgdef`` +
    ``rihs01``. ``compression='zstd'`` compresses MCAP chunks (readable by every MCAP tool).
    """

    def __init__(
        self,
        out_dir: str | os.PathLike[str],
        *,
        split: SplitPolicy | None = None,
        compression: str = 'none',
        typestore: Any = None,
        custom_data: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(out_dir)
        if self.path.exists():
            raise BagError(f'{self.path}: exists already; record to a new directory')
        if compression not in ('none', 'zstd'):
            raise BagError(f'compression must be none or zstd, got {compression!r}')
        self.split = split or SplitPolicy()
        self._compression = (CompressionMode.STORAGE if compression == 'zstd'
                             else CompressionMode.NONE)
        self._typestore = typestore
        self._custom = dict(custom_data or {})
        self._topics: list[_Topic] = []
        self._by_name: dict[str, int] = {}
        self._files: list[_FileStats] = []
        self._storage: McapWriter | None = None
        try:
            self.path.mkdir(parents=True)
        except OSError as err:
            raise BagError(f'{self.path}: cannot create bag directory: {err.strerror}') from err
        self._open_file()

    # -- topics ----------------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, *, offered_qos: Sequence[Qos] = (),
                  msgdef: str | None = None, rihs01: str | None = None) -> int:
        """Register a topic (once) and return its handle."""
        if name in self._by_name:
            return self._by_name[name]
        if msgdef is None or rihs01 is None:
            if self._typestore is None:
                from ros_cw_safety.bag.reader import make_typestore

                self._typestore = make_typestore()
            if msgtype not in self._typestore.fielddefs:
                raise BagError(f'{name}: no message definition known for {msgtype}')
            msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
            rihs01 = self._typestore.hash_rihs01(msgtype)
        conn = Connection(
            id=len(self._topics) + 1, topic=name, msgtype=msgtype,
            msgdef=MessageDefinition(MessageDefinitionFormat.MSG, msgdef), digest=rihs01,
            msgcount=0,
            ext=ConnectionExtRosbag2(serialization_format='cdr',
                                     offered_qos_profiles=list(offered_qos)),
            owner=self,
        )
        self._topics.append(_Topic(conn, TopicStats(name, msgtype), list(offered_qos)))
        self._by_name[name] = len(self._topics) - 1
        assert self._storage is not None
        self._add_to_storage(self._storage, self._topics[-1])
        self._write_metadata()
        return len(self._topics) - 1

    def _add_to_storage(self, storage: McapWriter, topic: _Topic) -> None:
        if not any(s.name == topic.conn.msgtype for s in storage.schemas):
            storage.add_msgtype(topic.conn)
        storage.add_connection(topic.conn, _qos_text(topic.offered_qos))

    # -- files -----------------------------------------------------------------------------
    def _open_file(self) -> None:
        f = self.path / f'{self.path.name}_{len(self._files)}.mcap'
        self._storage = McapWriter(_FileDest(f), self._compression)  # type: ignore[arg-type]
        self._files.append(_FileStats(f))
        for topic in self._topics:
            self._add_to_storage(self._storage, topic)
        self._write_metadata()

    def _close_file(self) -> None:
        assert self._storage is not None
        self._storage.close(METADATA_VERSION, self._metadata_text(inner=True))
        self._storage = None

    def file_bytes(self) -> int:
        """Bytes of the current file, pending chunk included."""
        st = self._storage
        return 0 if st is None else st.bio.tell() + st.chunk.bio.tell()

    def write(self, handle: int, stamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized message (bag time ``stamp_ns``)."""
        if self._storage is None:
            raise BagError(f'{self.path}: bag is closed')
        cur = self._files[-1]
        if self.split.should_split(self.file_bytes(), cur.start_ns if cur.count else None,
                                   stamp_ns):
            self._close_file()
            self._open_file()
            cur = self._files[-1]
        topic = self._topics[handle]
        assert self._storage is not None
        self._storage.write(topic.conn, stamp_ns, data)
        cur.count += 1
        cur.start_ns = min(cur.start_ns, stamp_ns)
        cur.end_ns = max(cur.end_ns, stamp_ns)
        topic.stats.written += 1
        topic.stats.bytes += len(data)

    def close(self) -> None:
        """Finish the last file (summary + footer) and write metadata.yaml."""
        if self._storage is not None:
            self._close_file()
            self._write_metadata()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def files(self) -> list[Path]:
        """Storage files so far."""
        return [f.path for f in self._files]

    @property
    def stats(self) -> list[TopicStats]:
        """Per-topic counters."""
        return [t.stats for t in self._topics]

    # -- metadata --------------------------------------------------------------------------
    def _metadata(self) -> dict[str, Any]:
        files = [f for f in self._files]
        count = sum(f.count for f in files)
        start = min((f.start_ns for f in files if f.count), default=0)
        end = max((f.end_ns for f in files if f.count), default=0)
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'relative_file_paths': [f.path.name for f in files],
            'duration': {'nanoseconds': max(0, end - start)},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': t.conn.topic,
                        'type': t.conn.msgtype,
                        'serialization_format': 'cdr',
                        'offered_qos_profiles': dump_qos_v9(t.offered_qos),
                        'type_description_hash': t.conn.digest,
                    },
                    'message_count': t.stats.written,
                }
                for t in self._topics
            ],
            'compression_format': '',
            'compression_mode': '',
            'files': [
                {
                    'path': f.path.name,
                    'starting_time': {'nanoseconds_since_epoch': f.start_ns if f.count else 0},
                    'duration': {'nanoseconds': max(0, f.end_ns - f.start_ns) if f.count else 0},
                    'message_count': f.count,
                }
                for f in files
            ],
            'custom_data': self._custom or None,
            'ros_distro': 'jazzy',
        }

    def _metadata_text(self, inner: bool = False) -> str:
        from ruamel.yaml import YAML

        yaml = YAML(typ='safe')
        yaml.default_flow_style = False
        stream = io.StringIO()
        md = self._metadata()
        yaml.dump(md if inner else {'rosbag2_bagfile_information': md}, stream)
        return stream.getvalue()

    def _write_metadata(self) -> None:
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(self._metadata_text(), 'utf8')
        tmp.replace(self.path / 'metadata.yaml')


def _qos_text(qos: Sequence[Qos]) -> str:
    """Offered QoS as the YAML text rosbag2 puts in MCAP channel metadata."""
    if not qos:
        return ''
    from ruamel.yaml import YAML

    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    stream = io.StringIO()
    yaml.dump(dump_qos_v9(list(qos)), stream)
    return stream.getvalue().strip()
