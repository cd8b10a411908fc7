"""
Cut a stream of VLP-16 data packets into revolutions (pure numpy).

Public API (stable; used by the driver node, ``cw-safety decode``, bag replay and evaluation)::

    asm = RevolutionAssembler(RevolutionConfig(cut_angle_deg=0.0, stamp_at='first'))
    for rev in asm.push(payload_or_batch, stamp_ns):   # bytes | list[bytes] | (N, 1206) uint8
        rev.points      # (M,) POINT_DTYPE, frame velodyne; ``time`` s relative to rev.stamp_ns
        rev.stamp_ns    # int, vehicle clock: time of the first (or last) point
        rev.n_packets, rev.lost_packets, rev.late_packets, rev.complete, rev.rpm, ...
    tail = asm.flush()     # the revolution in progress (end of input, stale input) or None
    asm.stats              # running totals (AssemblerStats)
    watch = CutWatch(cut_angle_deg)   # a live driver: push once per revolution, not per read
    if watch.passes_cut(batch): asm.push(held_batches + batch, ...)

``stamp_ns`` passed to ``push`` is the host receive time of each packet (pcap: capture time;
bag: the packet stamp). :class:`~ros_cw_safety.velodyne.clock.SensorClock` maps the packets'
own timestamps onto it, so point times carry no receive jitter.

How revolutions are cut: every point's azimuth is unwrapped relative to the cut angle along
the packet stream (steps between packets taken in (-180, 180] deg, and whole turns added when
the sensor time between packets says turns were missed), so revolution ``k`` holds exactly the
points whose unwrapped azimuth lies in ``[360 k, 360 (k + 1))``. The cut is per point, not per
packet; a reordered packet lands in the revolution its azimuth belongs to; a packet that
belongs to an already published revolution is dropped and counted as late. Works for any
rotation rate 300-1200 rpm (the rate is measured from azimuth over sensor time).

Lost packets are counted from sensor-time gaps (more than one packet period between
consecutive packets, 1.327 ms single return / 0.664 ms dual), or from the azimuth step when the
timestamps are unusable; a late packet that fills a counted gap is taken off the count again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from ros_cw_safety.config import meta, validate
from ros_cw_safety.points import POINT_DTYPE
from ros_cw_safety.velodyne import vlp16
from ros_cw_safety.velodyne.clock import ClockConfig, SensorClock
from ros_cw_safety.velodyne.decoder import (
    KNOWN_PRODUCTS,
    REASON_NAMES,
    DecodedPackets,
    Vlp16Decoder,
    Vlp16DecoderConfig,
    azimuth_steps_to_deg,
    pack_payloads,
)

# A sensor-time step beyond this (or backwards beyond it) restarts the azimuth unwrap: the
# sensor was off, or its clock jumped; the revolution in progress is closed as incomplete.
RESTART_GAP_S = 1.0


@dataclass(frozen=True)
class RevolutionConfig:
    """Revolution assembly settings (with the decoder's and the clock mapping's)."""

    cut_angle_deg: float = field(default=0.0, metadata=meta(
        'Azimuth where one revolution ends and the next begins, deg clockwise from the '
        'sensor front; 0 cuts at the azimuth wrap.', min=0.0, max=360.0))
    stamp_at: str = field(default='first', metadata=meta(
        'Stamp each revolution with the time of its first or last point.',
        choices=('first', 'last')))
    decoder: Vlp16DecoderConfig = field(default_factory=Vlp16DecoderConfig)
    clock: ClockConfig = field(default_factory=ClockConfig)

    def __post_init__(self) -> None:
        validate(self)


@dataclass
class Revolution:
    """
    One revolution of points.

    ``points`` (M,) POINT_DTYPE in frame velodyne, in firing order, ``time`` in seconds
    relative to ``stamp_ns`` (vehicle clock, int ns); ``first_point_ns``/``last_point_ns`` the
    absolute times of its first and last point.
    """

    points: np.ndarray
    stamp_ns: int
    first_point_ns: int
    last_point_ns: int
    n_packets: int  # packets with at least one point in this revolution
    lost_packets: int  # counted while this revolution was assembled
    late_packets: int
    malformed_packets: int
    azimuth_coverage_deg: float  # first to last point
    complete: bool  # began at the cut (not the first after start-up or a restart) and ended by it
    rpm: float  # rotation rate measured from azimuth over sensor time
    return_mode: int  # 0x37 strongest / 0x38 last / 0x39 dual (of the last packet)

    @property
    def n_points(self) -> int:
        """Number of points."""
        return int(self.points.size)


@dataclass
class AssemblerStats:
    """Running totals since start-up."""

    packets: int = 0  # all data packets pushed
    valid_packets: int = 0
    malformed_packets: int = 0
    malformed_by_reason: dict[str, int] = field(default_factory=dict)
    lost_packets: int = 0
    late_packets: int = 0
    revolutions: int = 0
    points: int = 0
    restarts: int = 0
    unexpected_products: set[int] = field(default_factory=set)
    last_return_mode: int = 0
    last_product: int = 0
    rpm: float = 0.0


_RECORD = np.dtype((np.void, POINT_DTYPE.itemsize))


def _take(points: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``points[index]`` as whole 24-byte records (a structured copy skips the pad byte)."""
    return points.view(_RECORD)[index].view(POINT_DTYPE)


def _wrap180(deg: np.ndarray) -> np.ndarray:
    """Angles into (-180, 180]."""
    return 180.0 - np.mod(180.0 - deg, 360.0)


class RevolutionAssembler:
    """Decodes packets and cuts them into revolutions; push in arrival order."""

    def __init__(self, cfg: RevolutionConfig | None = None) -> None:
        self.cfg = cfg or RevolutionConfig()
        self.decoder = Vlp16Decoder(self.cfg.decoder)
        self.clock = SensorClock(self.cfg.clock)
        self.stats = AssemblerStats()
        self._rate_dps = vlp16.RPM_DEFAULT * 6.0  # deg/s, measured
        self._rate_known = False
        self._reset_stream()

    # --- public ------------------------------------------------------------------------------
    def push(self, payloads: bytes | Sequence[bytes] | np.ndarray,
             stamp_ns: int | Sequence[int] | np.ndarray,
             size_ok: np.ndarray | None = None) -> list[Revolution]:
        """
        Add packets (one payload or a batch) received at ``stamp_ns``; return finished revs.

        ``size_ok`` (N,) bool may mark rows of an (N, 1206) array that were not 1206-byte
        packets (a socket reader's short or truncated datagrams): they count as malformed.
        """
        if isinstance(payloads, (bytes, bytearray, memoryview)):
            payloads, size_ok = pack_payloads([payloads])
        elif not isinstance(payloads, np.ndarray):
            payloads, size_ok = pack_payloads(list(payloads))
        elif payloads.ndim == 1:
            payloads, size_ok = pack_payloads([payloads.tobytes()])
        recv = np.atleast_1d(np.asarray(stamp_ns, np.int64))
        n = payloads.shape[0]
        if recv.size == 1 and n != 1:
            recv = np.full(n, recv[0], np.int64)
        if n == 0:
            return []
        payloads, info = self.decoder.inspect(payloads, size_ok)
        return self._ingest(payloads, info, recv)

    def flush(self) -> Revolution | None:
        """Close the revolution in progress (end of input, stale input); None when empty."""
        rev = self._close(complete=False)
        self._reset_stream()
        return rev

    # --- internals ---------------------------------------------------------------------------
    def _reset_stream(self) -> None:
        self._prev_az: float | None = None  # first azimuth of the previous packet, deg
        self._prev_u = 0.0  # its unwrapped azimuth relative to the cut, deg
        self._prev_t_us: int | None = None  # its unwrapped sensor time
        self._head_t_us: int | None = None  # newest sensor time seen
        self._cur_rev: int | None = None  # index of the revolution being assembled
        self._cur_started_at_cut = False
        self._chunks: list[tuple[np.ndarray, np.ndarray]] = []
        self._cur_packets = 0
        self._cur_lost = 0
        self._cur_late = 0
        self._cur_malformed = 0
        self._emitted_any = False

    def _ingest(self, payloads: np.ndarray, info: np.ndarray,
                recv_ns: np.ndarray) -> list[Revolution]:
        st = self.stats
        n = info.size
        st.packets += n
        valid = info['valid']
        n_bad = n - int(np.count_nonzero(valid))
        if n_bad:
            st.malformed_packets += n_bad
            self._cur_malformed += n_bad
            for code in np.unique(info['reason'][~valid]):
                name = REASON_NAMES[int(code)]
                st.malformed_by_reason[name] = st.malformed_by_reason.get(name, 0) + int(
                    np.count_nonzero(info['reason'] == code))
        vidx = np.flatnonzero(valid)
        if vidx.size == 0:
            return []
        st.valid_packets += vidx.size
        products = info['product'][vidx]
        if products.min() != products.max() or int(products[0]) not in KNOWN_PRODUCTS:
            for p in np.unique(products):
                if int(p) not in KNOWN_PRODUCTS:
                    st.unexpected_products.add(int(p))
        st.last_product = int(info['product'][vidx[-1]])
        st.last_return_mode = int(info['return_mode'][vidx[-1]])
        # Vehicle-clock time of each valid packet's first firing; the points are stamped
        # with it (plus their firing offsets) by the decoder.
        host_ns = self.clock.map(info['sensor_time_us'][vidx], recv_ns[vidx])
        stamps = np.zeros(n, np.int64)
        stamps[vidx] = host_ns
        batch = self.decoder.decode_inspected(payloads, info, stamps, point_time=False)
        sensor_us = host_ns // 1000  # monotonic with the sensor time within a mapping
        revs: list[Revolution] = []
        # Restart the unwrap at large sensor-time gaps (sensor off, clock jump).
        prev_t = sensor_us[0] if self._prev_t_us is None else self._prev_t_us
        dt_all = np.diff(np.concatenate([[prev_t], sensor_us])) * 1e-6
        restarts = np.flatnonzero(np.abs(dt_all) > RESTART_GAP_S)
        bounds = [0, *restarts.tolist(), vidx.size]
        for a, b in zip(bounds[:-1], bounds[1:], strict=False):
            if a == b:
                continue
            if a in restarts:
                st.restarts += 1
                tail = self._close(complete=False)
                if tail is not None:
                    revs.append(tail)
                self._reset_stream()
            revs.extend(self._ingest_run(batch, vidx[a:b], host_ns[a:b]))
        return revs

    def _ingest_run(self, batch: DecodedPackets, vidx: np.ndarray,
                    host_ns: np.ndarray) -> list[Revolution]:
        """Packets ``vidx`` (valid, no restart inside) with their vehicle-clock stamps."""
        st = self.stats
        info = batch.packets
        mode = info['return_mode'][vidx]
        period_us = np.where(mode == vlp16.RETURN_MODE_DUAL,
                             vlp16.PACKET_DURATION_DUAL_S, vlp16.PACKET_DURATION_SINGLE_S) * 1e6
        t_us = host_ns.astype(np.float64) * 1e-3
        az = info['azimuth_first_deg'][vidx].astype(np.float64)
        prev_t = t_us[0] - period_us[0] if self._prev_t_us is None else self._prev_t_us
        prev_az = az[0] if self._prev_az is None else self._prev_az
        t_prev = np.concatenate([[prev_t], t_us[:-1]])
        az_prev = np.concatenate([[prev_az], az[:-1]])
        dt_s = (t_us - t_prev) * 1e-6
        # --- rotation rate, from steps between consecutive in-order packets
        step = _wrap180(az - az_prev)
        ok = (dt_s > 0) & (dt_s < 0.01) & (step > 0)
        if self._prev_az is None:
            ok[0] = False
        if ok.any():
            rate = float(step[ok].sum() / dt_s[ok].sum())
            if vlp16.RPM_MIN * 6.0 * 0.5 <= rate <= vlp16.RPM_MAX * 6.0 * 1.5:
                self._rate_dps = rate if not self._rate_known else \
                    0.8 * self._rate_dps + 0.2 * rate
                self._rate_known = True
        st.rpm = self._rate_dps / 6.0
        # --- unwrapped azimuth of each packet start relative to the cut
        turns = np.rint((dt_s * self._rate_dps - step) / 360.0)
        if self._prev_az is None:
            start_u = (az[0] - self.cfg.cut_angle_deg) % 360.0
            inc = step + 360.0 * turns
            inc[0] = 0.0
            u = start_u + np.cumsum(inc)
        else:
            u = self._prev_u + np.cumsum(step + 360.0 * turns)
        # --- lost / late packets against the newest sensor time seen
        head0 = t_us[0] - period_us[0] if self._head_t_us is None else self._head_t_us
        head = np.maximum.accumulate(np.concatenate([[head0], t_us]))
        fwd = t_us - head[:-1]
        late = fwd <= 0
        gaps = np.where(late, 0.0, np.rint(fwd / period_us) - 1.0)
        lost = int(np.clip(gaps, 0, None).sum()) - int(np.count_nonzero(late))
        st.lost_packets = max(0, st.lost_packets + lost)
        self._cur_lost = max(0, self._cur_lost + lost)
        self._head_t_us = float(head[-1])
        self._prev_t_us, self._prev_az, self._prev_u = float(t_us[-1]), float(az[-1]), float(u[-1])
        # --- revolution index of each point. Per packet from its azimuth range; per point
        # only for the packets that straddle a cut (about one per revolution).
        pts_of = batch.packets['n_points'][vidx].astype(np.int64)
        ends = np.cumsum(pts_of)
        p0 = int(np.searchsorted(batch.point_packet, vidx[0])) if vidx.size else 0
        sl = slice(p0, p0 + int(ends[-1]))
        pts, t_ns = batch.points[sl], batch.point_time_ns[sl]
        span = batch.packets['azimuth_span_deg'][vidx].astype(np.float64)
        prev_rev = np.floor(u / 360.0).astype(np.int64)
        # margins: float rounding may put a point a hair before the packet azimuth
        r_lo = np.floor((u - 0.01) / 360.0).astype(np.int64)
        r_hi = np.floor((u + span + 0.01) / 360.0).astype(np.int64)
        straddle = np.flatnonzero((r_lo != r_hi) & (pts_of > 0))
        if straddle.size == 0 and prev_rev.min() == prev_rev.max():
            rev = None  # the common case: every point in one revolution
            pos = None
        else:
            pos = np.repeat(np.arange(vidx.size), pts_of)
            rev = prev_rev[pos]
            if straddle.size:
                on = np.zeros(vidx.size, bool)
                on[straddle] = True
                m = on[pos]
                k = pos[m]
                # offset from the packet's first azimuth, in [-90, 270)
                paz = azimuth_steps_to_deg(batch.azimuth_steps[sl][m])
                pu = u[k] + (np.mod(paz - az[k] + 90.0, 360.0) - 90.0)
                rev[m] = np.floor(pu / 360.0).astype(np.int64)
        out: list[Revolution] = []
        if self._cur_rev is None:
            first = int(prev_rev[0]) if rev is None or rev.size == 0 else int(rev.min())
            self._cur_rev = min(first, int(prev_rev[0]))
            self._cur_started_at_cut = False
        if rev is None:
            r = int(prev_rev[0])
            if r < self._cur_rev:  # a whole batch of an already published revolution
                n_late = int(np.count_nonzero(pts_of))
                st.late_packets += n_late
                self._cur_late += n_late
            elif pts.size:
                self._advance_to(r, out)
                self._chunks.append((pts, t_ns))
                self._cur_packets += int(np.count_nonzero(pts_of))
        else:
            # Points of revolutions already published arrive late: drop, count their packets.
            old = rev < self._cur_rev
            if old.any():
                n_late = np.unique(pos[old]).size
                st.late_packets += n_late
                self._cur_late += n_late
                keep = ~old
                pts, rev, t_ns, pos = _take(pts, keep), rev[keep], t_ns[keep], pos[keep]
            step = np.diff(rev)
            in_order = not (step < 0).any()
            if not in_order:
                order = np.argsort(rev, kind='stable')
                pts, rev, t_ns, pos = _take(pts, order), rev[order], t_ns[order], pos[order]
                step = np.diff(rev)
            # rev is sorted now: its runs are the revolutions (no np.unique sort needed)
            starts = [0, *(np.flatnonzero(step) + 1).tolist()] if rev.size else []
            stops = [*starts[1:], rev.size]
            for a, b in zip(starts, stops, strict=False):
                self._advance_to(int(rev[a]), out)
                self._chunks.append((pts[a:b], t_ns[a:b]))
                run = pos[a:b]
                self._cur_packets += 1 + int(np.count_nonzero(np.diff(run))) if in_order \
                    else np.unique(run).size
        # a packet start beyond the current revolution with no points (all filtered) still cuts
        self._advance_to(int(prev_rev[-1]), out)
        return out

    def _advance_to(self, rev: int, out: list[Revolution]) -> None:
        """Close revolutions until ``rev`` is the one being assembled."""
        while rev > self._cur_rev:
            done = self._close(complete=self._cur_started_at_cut)
            if done is not None:
                out.append(done)
            self._cur_rev += 1
            self._cur_started_at_cut = True

    def _close(self, complete: bool) -> Revolution | None:
        """Turn the accumulated chunks into a Revolution (None when nothing accumulated)."""
        chunks, self._chunks = self._chunks, []
        n_packets, lost, late, bad = (self._cur_packets, self._cur_lost, self._cur_late,
                                      self._cur_malformed)
        self._cur_packets = self._cur_lost = self._cur_late = self._cur_malformed = 0
        if not chunks:
            return None
        # np.concatenate packs structured dtypes (drops POINT_DTYPE's padding) and structured
        # copies skip the padding byte: join and copy the records as opaque 24-byte items.
        if len(chunks) == 1:
            pts, t_ns = chunks[0][0].view(_RECORD).copy().view(POINT_DTYPE), chunks[0][1]
        else:
            pts = np.concatenate([c[0].view(_RECORD) for c in chunks]).view(POINT_DTYPE)
            t_ns = np.concatenate([c[1] for c in chunks])
        if t_ns.size > 1 and np.any(np.diff(t_ns) < 0):  # reordered packets: firing order
            order = np.argsort(t_ns, kind='stable')
            pts, t_ns = _take(pts, order), t_ns[order]
        if t_ns.size == 0:
            return None
        first, last = int(t_ns[0]), int(t_ns[-1])
        stamp = first if self.cfg.stamp_at == 'first' else last
        np.multiply(t_ns - stamp, 1e-9, out=pts['time'], casting='unsafe')
        coverage = float((last - first) * 1e-9 * self._rate_dps)
        self.stats.revolutions += 1
        self.stats.points += int(pts.size)
        return Revolution(
            points=pts, stamp_ns=stamp, first_point_ns=first, last_point_ns=last,
            n_packets=n_packets, lost_packets=lost, late_packets=late, malformed_packets=bad,
            azimuth_coverage_deg=min(coverage, 360.0), complete=complete,
            rpm=self._rate_dps / 6.0, return_mode=self.stats.last_return_mode,
        )


_BACKLOG_PACKETS = 100  # (a tenth of a turn at 600 rpm is ~23 dual-return packets)


class CutWatch:
    """
    Says, from the raw first-block azimuths alone, when received packets may close a revolution.

    A live driver reads packets every ~20 ms but needs to assemble only once per revolution:
    it keeps the packets until a read passes the cut angle, then pushes them to the
    :class:`RevolutionAssembler` in one call: the same revolutions, published as early, with
    one decode per revolution instead of five. It looks at two bytes of the last packet of a
    read; a garbage azimuth only causes an early push (the assembler decides the cut) or a
    late one (the driver also pushes after a bounded wait).
    """

    def __init__(self, cut_angle_deg: float = 0.0) -> None:
        self._cut = int(round(cut_angle_deg * 100.0)) % 36000
        self._prev: int | None = None  # last first-block azimuth relative to the cut, 0.01 deg

    def passes_cut(self, payloads: np.ndarray) -> bool:
        """True when the azimuth wraps past the cut in ``payloads`` (N, 1206) uint8."""
        n = payloads.shape[0]
        if n == 0:
            return False
        # Only the last packet's block-0 azimuth: a read of a few packets spans a few degrees,
        # so a wrap since the previous read shows as a step back of more than half a turn (a
        # reordered packet steps back a little). A large read (a backlog) may span a turn.
        rel = (int(payloads[-1, 2]) | int(payloads[-1, 3]) << 8) - self._cut
        rel %= 36000
        prev, self._prev = self._prev, rel
        return n > _BACKLOG_PACKETS or (prev is not None and rel < prev - 18000)

    def reset(self) -> None:
        """Forget the last azimuth (after an outage)."""
        self._prev = None


