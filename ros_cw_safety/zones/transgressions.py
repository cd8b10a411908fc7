"""
The append-only transgression log (JSON lines): one line per DANGER episode, for site records.

The only file writer of the zones package; the node owns it. Each line is flushed and
fsync'ed as it is written, so a power cut loses at most the episode in progress.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
from pathlib import Path

from ros_cw_safety.zones.alerts import Transgression


def transgression_record(t: Transgression) -> dict:
    """The JSON record of one episode (times in ns and ISO 8601 UTC)."""
    def iso(ns: int) -> str:
        return dt.datetime.fromtimestamp(ns * 1e-9, tz=dt.UTC).isoformat(
            timespec='milliseconds')

    d = t.min_distance_to_bucket_m
    return {
        'start': iso(t.start_ns), 'end': iso(t.end_ns),
        'start_ns': t.start_ns, 'end_ns': t.end_ns, 'duration_s': round(t.duration_s, 3),
        'track_id': t.track_id, 'worker_id': t.worker_id, 'worker_name': t.worker_name,
        'zone': t.zone, 'zone_category': t.zone_category,
        'min_distance_to_bucket_m': round(d, 3) if math.isfinite(d) else None,
    }


class TransgressionLog:
    """Appends records to ``path`` (created with its folder); never truncates."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(os.path.expanduser(str(path)))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, 'a', encoding='utf-8')  # noqa: SIM115 - closed in close()
        self.written = 0

    def write(self, transgressions: list[Transgression]) -> None:
        """Append episodes, durably."""
        if not transgressions:
            return
        for t in transgressions:
            self._fh.write(json.dumps(transgression_record(t), sort_keys=True) + '\n')
            self.written += 1
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        """Close the file."""
        if not self._fh.closed:
            self._fh.close()
