"""
velodyne_msgs/VelodyneScan (ROS Velodyne driver, Autoware nebula) -> revolutions (pure).

The packets go through the project's own VLP-16 core (:mod:`ros_cw_safety.velodyne`): the same
decoder and revolution assembly as the live driver, so a recording of another driver's raw
packets gives exactly the clouds our driver would have published. Each packet keeps the stamp
the recording driver gave it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from ros_cw_safety.bag.reader import VELODYNE_SCAN, make_typestore

# The end-of-bag remainder is published only when it is nearly a whole turn.
MIN_TAIL_COVERAGE_DEG = 300.0


class ScanToRevolutions:
    """
    Feeds the packets of VelodyneScan CDR messages to the driver's RevolutionAssembler.

    ``push(cdr)`` returns the revolutions completed by that scan (the assembler cuts per point
    at the cut angle, so a scan whose last packet crosses it completes its own revolution);
    ``flush()`` returns the one in progress at the end of the bag, unless it is only the few
    points of a last packet past the cut (counted in ``dropped_tail_points``, not published: a
    sliver is not a revolution). Undecodable messages are counted in ``bad_messages``.
    """

    def __init__(self, typestore: Any = None, config: Any = None) -> None:
        from ros_cw_safety.velodyne.revolution import RevolutionAssembler, RevolutionConfig

        self._store = typestore if typestore is not None else make_typestore()
        self._assembler = RevolutionAssembler(config or RevolutionConfig())
        self.bad_messages = 0
        self.packets = 0
        self.dropped_tail_points = 0

    def push(self, cdr: bytes) -> list[Any]:
        """Revolutions completed by one VelodyneScan message."""
        try:
            scan = self._store.deserialize_cdr(cdr, VELODYNE_SCAN)
        except Exception:  # noqa: BLE001 - rosbags raises several types for a corrupt message
            self.bad_messages += 1
            return []
        packets = scan.packets
        if not packets:
            return []
        # One batch per scan: the decoder is vectorised over packets.
        payloads = np.stack([np.asarray(p.data, np.uint8) for p in packets])
        stamps = np.array([int(p.stamp.sec) * 1_000_000_000 + int(p.stamp.nanosec)
                           for p in packets], np.int64)
        self.packets += len(packets)
        return self._assembler.push(payloads, stamps)

    def flush(self) -> list[Any]:
        """The revolution still being assembled (end of the bag)."""
        rest = self._assembler.flush()
        if rest is None:
            return []
        if rest.azimuth_coverage_deg < MIN_TAIL_COVERAGE_DEG:
            self.dropped_tail_points += rest.n_points
            return []
        return [rest]

    @property
    def stats(self) -> Any:
        """The assembler's running totals (packets, malformed, lost, revolutions)."""
        return self._assembler.stats

