"""
Map the VLP-16's microseconds-past-the-hour onto the vehicle clock (pure numpy).

Public API::

    clock = SensorClock(ClockConfig())
    host_ns = clock.map(sensor_time_us, receive_ns)   # (N,) uint32, (N,) int64 -> (N,) int64
    clock.state, clock.offset_ns, clock.jumps, clock.rollovers

The sensor stamps each packet with the time of its first firing in microseconds past the top of
the hour (its own clock: free-running from power-on, or GPS/PPS-disciplined). The host stamps
each packet when it receives it (or the capture time of a pcap). A packet's receive delay
``receive - sensor`` is the fixed offset between the clocks plus a positive, jittery transport
delay; the minimum delay over time is therefore the offset (plus the smallest transport delay),
and ``host = sensor + offset`` stamps every packet with the vehicle-clock time of its first
firing, free of receive jitter. The minimum is allowed to rise slowly (``drift_ppm``) so a
sensor clock that runs slower than the host is followed too.

- hour rollover: the microsecond counter wraps at 3.6e9; a backwards step of more than half an
  hour is a rollover, so the unwrapped sensor time keeps increasing;
- clock jump (sensor re-synchronised, host clock stepped): the delay changes by more than
  ``jump_threshold_s`` — at once when delays shrink, or when they stay larger for
  ``jump_confirm_s`` (a congested link only delays some packets). The mapping is re-anchored and
  the jump counted; ``state`` says 'unmapped', 'locked' or 'suspect' (delays grew, unconfirmed).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ros_cw_safety.config import meta, validate

HOUR_US = 3_600_000_000
_HALF_HOUR_US = HOUR_US // 2

STATE_UNMAPPED = 'unmapped'
STATE_LOCKED = 'locked'
STATE_SUSPECT = 'suspect'


@dataclass(frozen=True)
class ClockConfig:
    """Sensor-clock mapping settings."""

    jump_threshold_s: float = field(default=0.05, metadata=meta(
        'A change of the receive delay beyond this is a clock jump, s.', min=0.001, max=60.0))
    jump_confirm_s: float = field(default=1.0, metadata=meta(
        'Delays that stay longer than the mapping by jump_threshold_s for this long are a jump, '
        's.', min=0.0, max=60.0))
    drift_ppm: float = field(default=200.0, metadata=meta(
        'How fast the mapping may follow a sensor clock slower than the host, ppm.',
        min=0.0, max=10000.0))

    def __post_init__(self) -> None:
        validate(self)


class SensorClock:
    """Robust sensor-time -> host-time mapping, fed batch by batch in arrival order."""

    def __init__(self, cfg: ClockConfig | None = None) -> None:
        self.cfg = cfg or ClockConfig()
        self.offset_ns: int | None = None  # host - unwrapped sensor, ns
        self.jumps = 0
        self.rollovers = 0
        self.state = STATE_UNMAPPED
        self._hour = 0  # hours added to the sensor counter
        self._last_us: int | None = None
        self._last_receive_ns: int | None = None
        self._high_since_ns: int | None = None

    def reset(self) -> None:
        """Forget the mapping (next packet re-anchors it)."""
        jumps, rollovers = self.jumps, self.rollovers
        self.__init__(self.cfg)  # type: ignore[misc]
        self.jumps, self.rollovers = jumps, rollovers

    def unwrap_us(self, sensor_time_us: np.ndarray) -> np.ndarray:
        """Unwrapped sensor time (int64 us from the hour of the first packet); counts rollovers."""
        us = np.asarray(sensor_time_us, np.int64)
        if us.size == 0:
            return us
        prev = np.empty_like(us)
        prev[0] = us[0] if self._last_us is None else self._last_us
        prev[1:] = us[:-1]
        step = us - prev
        hours = np.cumsum((step < -_HALF_HOUR_US).astype(np.int64)
                          - (step > _HALF_HOUR_US).astype(np.int64))
        self.rollovers += int(np.count_nonzero(step < -_HALF_HOUR_US))
        out = us + (self._hour + hours) * HOUR_US
        self._hour += int(hours[-1])
        self._last_us = int(us[-1])
        return out

    def map(self, sensor_time_us: np.ndarray, receive_ns: np.ndarray) -> np.ndarray:
        """Vehicle-clock ns of each packet's first firing (arrays in arrival order)."""
        receive_ns = np.asarray(receive_ns, np.int64)
        sensor_ns = self.unwrap_us(sensor_time_us) * 1000
        if sensor_ns.size == 0:
            return sensor_ns
        delay = receive_ns - sensor_ns
        thr = int(self.cfg.jump_threshold_s * 1e9)
        out = np.empty_like(sensor_ns)
        # A jump inside the batch splits it: each part is mapped with its own offset.
        cuts = np.flatnonzero(np.abs(np.diff(delay)) > thr) + 1
        start = 0
        for stop in [*cuts.tolist(), delay.size]:
            offset = self._update(delay[start:stop], int(receive_ns[stop - 1]))
            out[start:stop] = sensor_ns[start:stop] + offset
            start = stop
        return out

    def _update(self, delay: np.ndarray, now_ns: int) -> int:
        """Advance the offset with one run of delays (no jump inside); returns it."""
        low = int(delay.min())
        thr = int(self.cfg.jump_threshold_s * 1e9)
        if self.offset_ns is None:
            self.offset_ns = low
            self.state = STATE_LOCKED
        else:
            elapsed = max(0, now_ns - (self._last_receive_ns or now_ns))
            allowed = self.offset_ns + int(elapsed * self.cfg.drift_ppm * 1e-6)
            if low < self.offset_ns - thr:
                self.jumps += 1  # delays shrank at once: the clocks moved against each other
                self.offset_ns = low
                self._high_since_ns = None
                self.state = STATE_LOCKED
            elif low > self.offset_ns + thr:
                if self._high_since_ns is None:
                    self._high_since_ns = now_ns
                if now_ns - self._high_since_ns >= int(self.cfg.jump_confirm_s * 1e9):
                    self.jumps += 1
                    self.offset_ns = low
                    self._high_since_ns = None
                    self.state = STATE_LOCKED
                else:
                    self.state = STATE_SUSPECT
            else:
                self.offset_ns = min(allowed, low)
                self._high_since_ns = None
                self.state = STATE_LOCKED
        self._last_receive_ns = now_ns
        return self.offset_ns
