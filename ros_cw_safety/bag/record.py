"""
The recorder core: what to record, with which QoS, and a never-silent write queue (no rclpy).

Subscription callbacks hand serialized messages to :class:`RecordingSession.offer`, which
never blocks: a bounded in-memory queue (by bytes) feeds a writer thread that appends to a
:class:`~ros_cw_safety.bag.writer.BagWriter` (MCAP, split by size or duration). A message that
does not fit in the queue, and every sample the middleware reports lost, is counted per topic
and reported; nothing is dropped silently. The rclpy side is
:mod:`ros_cw_safety.bag.record_command`.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Sequence

from ros_cw_safety import contract
from ros_cw_safety.bag.replay import QosSpec, absolute
from ros_cw_safety.bag.writer import BagWriter
from rosbags.interfaces import Qos, QosDurability, QosReliability

# The graph's inputs and decisions: sensor inputs (points or packets, beacon sightings),
# odometry, tracks, identities, alerts, zones, activities, and the simulator's truth when a
# simulated run is recorded (so it can be scored again after replay).
DEFAULT_TOPICS = tuple(absolute(t) for t in (
    contract.TOPIC_POINTS, 'velodyne_packets', contract.TOPIC_SIGHTINGS, contract.TOPIC_ODOM,
    contract.TOPIC_TRACKS, contract.TOPIC_IDENTIFIED, contract.TOPIC_ALERTS,
    contract.TOPIC_ZONES, contract.TOPIC_ACTIVITIES, contract.TOPIC_SIM_TRUTH,
))

# Never recorded with --all: the recorder's and player's own plumbing.
IGNORED_WITH_ALL = ('/rosout', '/parameter_events')


def subscription_qos(offers: Sequence[Qos]) -> QosSpec:
    """
    The subscription QoS that receives from every recorded publisher (rosbag2's rule).

    Reliable only when every publisher is reliable (a reliable reader does not match a
    best-effort writer); transient-local only when all are, so latched state (zones) is
    recorded from before the recorder started.
    """
    known = [q for q in offers if q.reliability in (QosReliability.RELIABLE,
                                                    QosReliability.BEST_EFFORT)]
    if not known:
        return QosSpec(reliable=False, transient_local=False, depth=100)
    reliable = all(q.reliability == QosReliability.RELIABLE for q in known)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in known)
    # Depth covers bursts while the callback hands messages to the queue.
    return QosSpec(reliable=reliable, transient_local=latched, depth=100)


def wanted_topic(name: str, topics: Sequence[str], record_all: bool,
                 exclude: Sequence[str] = ()) -> bool:
    """Whether a topic seen in the graph is to be recorded."""
    if name in {absolute(t) for t in exclude}:
        return False
    if record_all:
        return name not in IGNORED_WITH_ALL
    return name in {absolute(t) for t in topics}


@dataclass
class TopicCounters:
    """Per-topic counters of a recording."""

    topic: str
    msgtype: str
    received: int = 0
    written: int = 0
    dropped_queue: int = 0  # did not fit in the write queue
    lost_transport: int = 0  # reported lost by the middleware (best-effort gaps)
    write_errors: int = 0

    @property
    def lost(self) -> int:
        """Every message that did not reach the bag."""
        return self.dropped_queue + self.lost_transport + self.write_errors


@dataclass
class RecordingSummary:
    """What a recording holds and what it lost."""

    path: str
    files: list[str]
    topics: list[TopicCounters] = field(default_factory=list)

    @property
    def lost(self) -> int:
        """Messages lost over all topics."""
        return sum(t.lost for t in self.topics)

    def lines(self) -> list[str]:
        """Human-readable report."""
        out = [f'recorded {sum(t.written for t in self.topics)} messages to {self.path} '
               f'({len(self.files)} file{"s" if len(self.files) != 1 else ""})']
        for t in sorted(self.topics, key=lambda x: x.topic):
            loss = (f', LOST {t.lost} (queue full {t.dropped_queue}, transport '
                    f'{t.lost_transport}, write errors {t.write_errors})' if t.lost else '')
            out.append(f'  {t.topic} [{t.msgtype}]: {t.written} written of {t.received} '
                       f'received{loss}')
        return out


class RecordingSession:
    """
    Thread-safe front of a BagWriter: ``offer`` from callbacks, a writer thread drains.

    ``max_queue_bytes`` bounds the memory held while the disk lags; beyond it messages are
    dropped and counted (a recorder must never stall the graph's executor).
    """

    def __init__(self, writer: BagWriter, max_queue_bytes: int = 256 * 2**20) -> None:
        self.writer = writer
        self.max_queue_bytes = max_queue_bytes
        self._queue: deque[tuple[int, int, bytes]] = deque()
        self._queued_bytes = 0
        self._cond = threading.Condition()
        self._closing = False
        self._write_lock = threading.Lock()  # add_topic vs write on the writer
        self.counters: list[TopicCounters] = []
        self._thread = threading.Thread(target=self._drain, name='bag-writer', daemon=True)
        self._thread.start()
        self.error: BaseException | None = None

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = ()) -> int:
        """Register a topic; returns the handle for :meth:`offer`."""
        with self._write_lock:
            handle = self.writer.add_topic(topic, msgtype, offered_qos=offered_qos)
        while len(self.counters) <= handle:
            self.counters.append(TopicCounters(topic, msgtype))
        return handle

    def offer(self, handle: int, stamp_ns: int, data: bytes) -> bool:
        """Queue one message (never blocks); False when it was dropped (and counted)."""
        c = self.counters[handle]
        c.received += 1
        with self._cond:
            if self._closing or self._queued_bytes + len(data) > self.max_queue_bytes:
                c.dropped_queue += 1
                return False
            self._queue.append((handle, stamp_ns, data))
            self._queued_bytes += len(data)
            self._cond.notify()
        return True

    def note_lost(self, handle: int, count: int) -> None:
        """Samples the middleware reports lost on a subscription."""
        self.counters[handle].lost_transport += int(count)

    @property
    def queued_bytes(self) -> int:
        """Bytes waiting for the disk."""
        return self._queued_bytes

    def _drain(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closing:
                    self._cond.wait(0.5)
                if not self._queue and self._closing:
                    return
                handle, stamp_ns, data = self._queue.popleft()
                self._queued_bytes -= len(data)
            try:
                with self._write_lock:
                    self.writer.write(handle, stamp_ns, data)
                self.counters[handle].written += 1
            except Exception as err:  # noqa: BLE001 - disk full etc.: count, keep the first
                self.counters[handle].write_errors += 1
                if self.error is None:
                    self.error = err

    def close(self) -> RecordingSummary:
        """Write everything queued, finish the bag, and return the summary."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join()
        with self._write_lock:
            self.writer.close()
        return RecordingSummary(str(self.writer.path), [str(f) for f in self.writer.files],
                                list(self.counters))
