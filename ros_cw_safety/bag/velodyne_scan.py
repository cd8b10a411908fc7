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


class ScanToRevolutions:
    """
    Feeds the packets of VelodyneScan CDR messages to the driver's RevolutionAssembler.

    ``push(cdr)`` returns the revolutions completed by that scan (a revolution closes when the
    next one's first packet arrives); ``flush()`` returns the last one at the end of the bag.
    Undecodable messages are counted in ``bad_messages`` and skipped.
    """

    def __init__(self, typestore: Any = None, decoder_config: Any = None) -> None:
        from ros_cw_safety.velodyne.decoder import Vlp16DecoderConfig
        from ros_cw_safety.velodyne.revolution import RevolutionAssembler

        self._store = typestore if typestore is not None else make_typestore()
        self._assembler = RevolutionAssembler(decoder_config or Vlp16DecoderConfig())
        self.bad_messages = 0
        self.packets = 0

    def push(self, cdr: bytes) -> list[Any]:
        """Revolutions completed by one VelodyneScan message."""
        try:
            scan = self._store.deserialize_cdr(cdr, VELODYNE_SCAN)
        except Exception:  # noqa: BLE001 - rosbags raises several types for a corrupt message
            self.bad_messages += 1
            return []
        out: list[Any] = []
        for pkt in scan.packets:
            stamp_ns = int(pkt.stamp.sec) * 1_000_000_000 + int(pkt.stamp.nanosec)
            out.extend(self._assembler.push(np.asarray(pkt.data, np.uint8).tobytes(), stamp_ns))
            self.packets += 1
        return out

    def flush(self) -> list[Any]:
        """The revolution still being assembled (end of the bag)."""
        flush = getattr(self._assembler, 'flush', None)
        if flush is None:
            return []
        rest = flush()
        if rest is None:
            return []
        return list(rest) if isinstance(rest, (list, tuple)) else [rest]
