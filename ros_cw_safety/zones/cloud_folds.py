"""
Which of the two clouds of a revolution the geofence folds in (pure).

The geofence hears every revolution twice: the driver's ``velodyne_points`` and extraction's
labelled copy of the same points. The door modifiers and the pit map need one of them, not
both: the labelled cloud while it arrives (noise removed, ground labelled for the pit), the raw
one only while the labelled stream is silent (extraction down or not run). Deserialising and
moving a full cloud into odom is the geofence's largest per-revolution cost; with doors and a
derived pit the node used to fold the raw cloud every revolution for the doors and, once per
pit period, the labelled copy of the same revolution again (doors included).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Fold:
    """What to do with one cloud: fold it at all, and into the pit map too."""

    fold: bool
    pit: bool


NO_FOLD = Fold(False, False)


class CloudFolds:
    """
    One fold per revolution, from the labelled cloud when it is live, else from the raw one.

    ``doors``: door modifiers are configured (every revolution is needed); ``pit``: the pit map
    is derived (folded at most every ``pit_period_s``); ``labelled_timeout_s``: the labelled
    stream counts as live this long after its last cloud. Times in seconds on one steady clock.
    """

    def __init__(self, doors: bool, pit: bool, pit_period_s: float,
                 labelled_timeout_s: float = 2.0) -> None:
        self.doors = doors
        self.pit = pit
        self.pit_period_s = pit_period_s
        self.labelled_timeout_s = labelled_timeout_s
        self._labelled_s = -math.inf
        self._pit_s = -math.inf

    def labelled_live(self, now_s: float) -> bool:
        """The labelled stream delivered within ``labelled_timeout_s``."""
        return now_s - self._labelled_s <= self.labelled_timeout_s

    def on_cloud(self, labelled: bool, now_s: float) -> Fold:
        """A cloud arrived (``labelled``: extraction's copy); what to fold from it."""
        if labelled:
            self._labelled_s = now_s
        elif self.labelled_live(now_s):
            return NO_FOLD  # the labelled copy of this revolution is (or will be) folded
        pit = self.pit and now_s - self._pit_s >= self.pit_period_s
        return Fold(self.doors or pit, pit)

    def pit_folded(self, now_s: float) -> None:
        """The pit map took a cloud at ``now_s`` (a cloud without a pose is not folded)."""
        self._pit_s = now_s
