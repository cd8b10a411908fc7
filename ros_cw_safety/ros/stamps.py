"""builtin_interfaces/Time <-> int nanoseconds (the project's absolute-time convention)."""

from __future__ import annotations

from builtin_interfaces.msg import Time

_NS = 1_000_000_000


def stamp_to_ns(stamp: Time) -> int:
    """Nanoseconds of a message stamp (works for rosbags' Time too: only sec/nanosec are read)."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def ns_to_stamp(stamp_ns: int) -> Time:
    """A message stamp for ``stamp_ns`` nanoseconds."""
    sec, nanosec = divmod(int(stamp_ns), _NS)
    return Time(sec=sec, nanosec=nanosec)
