"""
VLP-16 data-packet decoder, vectorised over a batch of packets (pure numpy).

Public API (stable; used by the driver node, the bag replay and the evaluation)::

    cfg = Vlp16DecoderConfig(min_range_m=0.4, max_range_m=130.0)
    decoder = Vlp16Decoder(cfg)
    batch = decoder.decode(payloads, stamps_ns)   # payloads (N, 1206) uint8, stamps (N,) int64
    batch.points          # (M,) POINT_DTYPE, metres, frame ``velodyne``; ``time`` in s
                          #   relative to ``batch.stamp_ns``
    batch.point_time_ns   # (M,) int64, absolute time of each point (stamps_ns + firing offset)
    batch.azimuth_deg     # (M,) float32, interpolated azimuth of each point, 0..360, clockwise
    batch.point_packet    # (M,) int32, index into the batch of each point's packet
    batch.packets         # (N,) PACKET_INFO_DTYPE: valid, reason, sensor_time_us, ...
    decoder.decode_bytes(list_of_bytes, stamps_ns)  # sizes checked; wrong sizes are malformed

``stamps_ns[i]`` is the vehicle-clock time of the first firing of packet ``i`` (the time the
packet's own timestamp field describes); :mod:`ros_cw_safety.velodyne.clock` maps the sensor's
microseconds-past-the-hour onto that clock, :mod:`ros_cw_safety.velodyne.revolution` cuts the
stream into revolutions.

Layout and timing follow the VLP-16 user manual (ch. 9): 12 blocks of (flag 0xFFEE, azimuth in
0.01 deg, 32 x (distance in 2 mm, reflectivity)), a 4-byte timestamp, the return-mode and
product bytes. Two firing sequences of 16 lasers per block; laser ``i`` of sequence ``s`` of
block ``b`` fires ``b * 110.592 + s * 55.296 + i * 2.304`` us after the packet timestamp (in
dual-return mode blocks come in pairs that share one firing, so ``b`` is the pair index), and
its azimuth is interpolated over the gap to the next block (pair) with that timing fraction.

Points are emitted in firing order (in dual mode the two returns of a firing are adjacent), so
the azimuth is non-decreasing within a packet. Coordinates follow REP 103 as the ROS Velodyne
driver does: ``x = r cos(w) cos(a)``, ``y = -r cos(w) sin(a)``, ``z = r sin(w)`` (+ the
manual's per-laser vertical offset when ``vertical_offset_correction``), with ``a`` the
clockwise azimuth and ``w`` the laser elevation.

Nothing in a packet can raise: a wrong size, a bad block flag, an azimuth >= 360 deg or an
unknown return-mode byte marks the packet invalid (``packets['reason']``) and drops it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from ros_cw_safety.config import meta, validate
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.points import (
    POINT_DTYPE,
    RETURN_LAST,
    RETURN_SECOND_STRONGEST,
    RETURN_STRONGEST,
)
from ros_cw_safety.velodyne import vlp16

# Why a packet was dropped (``PACKET_INFO_DTYPE['reason']``).
REASON_OK = 0
REASON_SIZE = 1  # payload is not 1206 bytes
REASON_FLAG = 2  # a block flag is not 0xFFEE
REASON_AZIMUTH = 3  # a block azimuth is >= 36000 (0.01 deg)
REASON_RETURN_MODE = 4  # return-mode byte is not 0x37, 0x38 or 0x39
REASON_NAMES = {
    REASON_OK: 'ok',
    REASON_SIZE: 'wrong size',
    REASON_FLAG: 'bad block flag',
    REASON_AZIMUTH: 'azimuth out of range',
    REASON_RETURN_MODE: 'unknown return mode',
}

# Known VLP-16-layout product bytes (VLP-16 / Puck LITE 0x22, Puck Hi-Res 0x24). 0x21 (the
# HDL-32E's id) is seen from real VLP-16s too, e.g. in the shared pcap.
KNOWN_PRODUCTS = (vlp16.PRODUCT_VLP16, vlp16.PRODUCT_PUCK_HIRES)

# Raw packet layout (little endian, unaligned).
_CHANNEL = np.dtype([('distance', '<u2'), ('reflectivity', 'u1')])
_BLOCK = np.dtype([('flag', '<u2'), ('azimuth', '<u2'),
                   ('channels', _CHANNEL, (vlp16.CHANNELS_PER_BLOCK,))])
PACKET_DTYPE = np.dtype([
    ('blocks', _BLOCK, (vlp16.BLOCKS_PER_PACKET,)),
    ('timestamp_us', '<u4'),
    ('return_mode', 'u1'),
    ('product', 'u1'),
])
assert PACKET_DTYPE.itemsize == vlp16.DATA_PACKET_SIZE

PACKET_INFO_DTYPE = np.dtype([
    ('valid', '?'),
    ('reason', 'u1'),  # REASON_*
    ('sensor_time_us', '<u4'),  # microseconds past the hour (sensor clock)
    ('return_mode', 'u1'),
    ('product', 'u1'),
    ('azimuth_first_deg', '<f4'),  # first block's azimuth
    ('azimuth_span_deg', '<f4'),  # first to last firing, deg (>= 0)
    ('n_points', '<u4'),  # points kept after filtering
])

_SEQ_US = vlp16.FIRING_SEQUENCE_S * 1e6
_LASER_US = vlp16.LASER_FIRING_S * 1e6
_BLOCK_US = 2 * _SEQ_US
_CH = np.arange(vlp16.CHANNELS_PER_BLOCK)
# Firing offset of each of the 32 channels inside its block, microseconds.
_CHANNEL_OFFSET_US = (_CH // vlp16.LASERS) * _SEQ_US + (_CH % vlp16.LASERS) * _LASER_US
_CHANNEL_FRACTION = _CHANNEL_OFFSET_US / _BLOCK_US  # of the azimuth gap to the next block
_LASER_OF_CHANNEL = _CH % vlp16.LASERS
# Azimuths are carried in steps of 0.001 deg (float32, exact for the 0.01 deg raw values).
_STEPS_PER_CDEG = 10
_STEP_TO_NEG_RAD = np.float32(-np.pi / 180000.0)


@dataclass(frozen=True)
class Vlp16DecoderConfig:
    """Decoder settings (point filters and corrections)."""

    min_range_m: float = field(default=vlp16.MIN_RANGE_M, metadata=meta(
        'Points closer than this are dropped (the VLP-16 near field is unreliable), m.',
        min=0.0, max=200.0))
    max_range_m: float = field(default=130.0, metadata=meta(
        'Points farther than this are dropped, m (a VLP-16 reports up to ~130 m).',
        min=0.1, max=250.0))
    fov_min_deg: float = field(default=0.0, metadata=meta(
        'Start of the kept azimuth sector, deg clockwise from the sensor front (x); '
        'a sector from fov_min_deg to fov_max_deg may wrap through 0.', min=0.0, max=360.0))
    fov_max_deg: float = field(default=360.0, metadata=meta(
        'End of the kept azimuth sector, deg; 0..360 keeps everything.', min=0.0, max=360.0))
    drop_identical_second_return: bool = field(default=True, metadata=meta(
        'In dual-return mode, drop the second return of a firing when it equals the first '
        '(same distance and reflectivity: the target gave one return only).'))
    vertical_offset_correction: bool = field(default=True, metadata=meta(
        "Add each laser's vertical origin offset from the VLP-16 manual (up to 11.2 mm) to z."))

    def __post_init__(self) -> None:
        validate(self)
        if self.min_range_m >= self.max_range_m:
            msg = (f'min_range_m: must be < max_range_m ({self.max_range_m}), '
                   f'got {self.min_range_m}')
            raise ConfigError(msg)
        if self.fov_min_deg == self.fov_max_deg:
            msg = f'fov_max_deg: must differ from fov_min_deg, got {self.fov_max_deg}'
            raise ConfigError(msg)

    @property
    def full_fov(self) -> bool:
        """True when the azimuth crop keeps the whole circle."""
        return self.fov_min_deg == 0.0 and self.fov_max_deg == 360.0


@dataclass
class DecodedPackets:
    """
    The points of a batch of packets and per-packet information.

    ``points`` (M,) POINT_DTYPE in frame ``velodyne`` with ``time`` in seconds relative to
    ``stamp_ns``; ``point_time_ns`` (M,) int64 absolute point times; ``azimuth_deg`` (M,)
    float32 (computed on first use); ``point_packet`` (M,) int32 batch index of each point's
    packet; ``packets`` (N,) PACKET_INFO_DTYPE.
    """

    points: np.ndarray
    point_time_ns: np.ndarray
    point_packet: np.ndarray
    packets: np.ndarray
    stamp_ns: int
    azimuth_steps: np.ndarray  # (M,) float32, azimuth in 0.001 deg, may pass 360 deg

    @functools.cached_property
    def azimuth_deg(self) -> np.ndarray:
        """(M,) float32 interpolated azimuth of each point, 0..360 deg, clockwise."""
        return azimuth_steps_to_deg(self.azimuth_steps)

    @property
    def n_valid(self) -> int:
        """Number of packets decoded."""
        return int(np.count_nonzero(self.packets['valid']))

    @property
    def n_malformed(self) -> int:
        """Number of packets dropped as malformed."""
        return int(self.packets.size - self.n_valid)


def azimuth_steps_to_deg(steps: np.ndarray) -> np.ndarray:
    """Azimuth in table steps (0.001 deg, up to 363 deg) -> [0, 360) deg float32."""
    a_deg = steps / np.float32(1000.0)  # (a division: 60 deg stays 60.0, no 60.000004)
    a_deg[a_deg >= np.float32(360.0)] -= np.float32(360.0)
    return a_deg


def empty_decoded(n_packets: int = 0) -> DecodedPackets:
    """A batch without points (all ``n_packets`` invalid)."""
    info = np.zeros(n_packets, PACKET_INFO_DTYPE)
    return DecodedPackets(np.zeros(0, POINT_DTYPE), np.zeros(0, np.int64),
                          np.zeros(0, np.int32), info, 0, np.zeros(0, np.float32))


def pack_payloads(payloads: Sequence[bytes | bytearray | memoryview]) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """
    Stack UDP payloads into an (N, 1206) uint8 array.

    Returns the array and an (N,) bool mask of payloads that had the right size (the rows of
    the others are zero, so they decode as malformed).
    """
    n = len(payloads)
    size_ok = np.fromiter((len(p) == vlp16.DATA_PACKET_SIZE for p in payloads), bool, n)
    if size_ok.all():
        buf = b''.join(payloads)
        return np.frombuffer(buf, np.uint8).reshape(n, vlp16.DATA_PACKET_SIZE), size_ok
    out = np.zeros((n, vlp16.DATA_PACKET_SIZE), np.uint8)
    for i in np.flatnonzero(size_ok):
        out[i] = np.frombuffer(payloads[i], np.uint8)
    return out, size_ok


class Vlp16Decoder:
    """Decodes batches of VLP-16 data packets into POINT_DTYPE points."""

    def __init__(self, cfg: Vlp16DecoderConfig | None = None) -> None:
        self.cfg = cfg or Vlp16DecoderConfig()
        # zero distance is "no return": never kept, whatever min_range_m says; the range test
        # is one unsigned compare, (d - min) <= (max - min), on the raw uint16 distances
        lo = int(np.ceil(max(1.0, self.cfg.min_range_m / vlp16.DISTANCE_RESOLUTION_M) - 1e-6))
        hi = int(np.floor(min(65535.0, self.cfg.max_range_m / vlp16.DISTANCE_RESOLUTION_M)
                          + 1e-6))
        self._min_raw, self._span_raw = np.uint16(lo), np.uint16(max(hi - lo, 0))
        self._fov = None if self.cfg.full_fov else (self.cfg.fov_min_deg % 360.0,
                                                    self.cfg.fov_max_deg % 360.0)
        self._layouts = {False: _Layout(False, self.cfg.vertical_offset_correction),
                         True: _Layout(True, self.cfg.vertical_offset_correction)}

    # --- public ------------------------------------------------------------------------------
    def decode_bytes(self, payloads: Sequence[bytes | bytearray | memoryview],
                     stamps_ns: np.ndarray | Sequence[int]) -> DecodedPackets:
        """Decode raw UDP payloads of any size (wrong sizes count as malformed)."""
        arr, size_ok = pack_payloads(payloads)
        return self.decode(arr, np.asarray(stamps_ns, np.int64), size_ok=size_ok)

    def decode(self, payloads: np.ndarray, stamps_ns: np.ndarray,
               size_ok: np.ndarray | None = None) -> DecodedPackets:
        """
        Decode ``payloads`` (N, 1206) uint8 stamped ``stamps_ns`` (N,) int64 (vehicle clock).

        Returns a :class:`DecodedPackets`; invalid packets contribute no points.
        """
        payloads, info = self.inspect(payloads, size_ok)
        stamps_ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        if stamps_ns.shape[0] != info.size:
            msg = f'stamps_ns has {stamps_ns.shape[0]} entries for {info.size} packets'
            raise ValueError(msg)
        return self.decode_inspected(payloads, info, stamps_ns)

    def inspect(self, payloads: np.ndarray,
                size_ok: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """
        Check the packets and read their headers: ``(payloads (N, 1206) uint8, info)``.

        ``info`` is (N,) PACKET_INFO_DTYPE with ``valid``/``reason``, the sensor time, return
        mode, product and first azimuth (``azimuth_span_deg`` and ``n_points`` are filled by
        :meth:`decode_inspected`). The revolution assembler maps the sensor times onto the
        vehicle clock between the two steps.
        """
        payloads = np.asarray(payloads)
        if payloads.ndim != 2 or payloads.shape[1] != vlp16.DATA_PACKET_SIZE or \
                payloads.dtype != np.uint8:
            n = payloads.shape[0] if payloads.ndim >= 1 else 0
            info = np.zeros(n, PACKET_INFO_DTYPE)
            info['reason'] = REASON_SIZE
            return np.zeros((n, vlp16.DATA_PACKET_SIZE), np.uint8), info
        if not payloads.flags.c_contiguous:
            payloads = np.ascontiguousarray(payloads)
        n = payloads.shape[0]
        raw = payloads.view(PACKET_DTYPE).reshape(n)
        info = np.zeros(n, PACKET_INFO_DTYPE)
        mode = raw['return_mode']
        info['sensor_time_us'] = raw['timestamp_us']
        info['return_mode'] = mode
        info['product'] = raw['product']
        azimuth = raw['blocks']['azimuth']  # (N, 12) uint16
        reason = np.where((mode < vlp16.RETURN_MODE_STRONGEST) | (mode > vlp16.RETURN_MODE_DUAL),
                          REASON_RETURN_MODE, REASON_OK).astype(np.uint8)
        reason[azimuth.max(axis=1) >= 36000] = REASON_AZIMUTH
        reason[(raw['blocks']['flag'] != vlp16.BLOCK_FLAG).any(axis=1)] = REASON_FLAG
        if size_ok is not None:
            reason[~np.asarray(size_ok, bool)] = REASON_SIZE
        info['reason'] = reason
        info['valid'] = reason == REASON_OK
        info['azimuth_first_deg'] = azimuth[:, 0] * vlp16.AZIMUTH_RESOLUTION_DEG
        return payloads, info

    def decode_inspected(self, payloads: np.ndarray, info: np.ndarray, stamps_ns: np.ndarray,
                         point_time: bool = True) -> DecodedPackets:
        """
        The points of packets checked by :meth:`inspect` (fills ``info``'s point fields).

        ``point_time=False`` leaves the points' ``time`` unset, for a caller that sets it
        relative to its own stamp from ``point_time_ns`` (the revolution assembler).
        """
        n = info.size
        valid = info['valid']
        dual = info['return_mode'] == vlp16.RETURN_MODE_DUAL
        n_dual = int(np.count_nonzero(valid & dual))
        n_single = int(np.count_nonzero(valid)) - n_dual
        if n_dual + n_single == 0:
            out = empty_decoded(n)
            out.packets = info
            return out
        stamp0 = int(stamps_ns[np.argmax(valid)])
        parts = []
        for is_dual, count in ((False, n_single), (True, n_dual)):
            if count == 0:
                continue
            if count == n:
                idx = None  # the whole batch: no row selection
            else:
                idx = np.flatnonzero(valid & (dual if is_dual else ~dual))
            parts.append(self._decode_group(payloads, idx, stamps_ns, stamp0, info, is_dual,
                                            point_time))
        if len(parts) == 1:
            pts, t_ns, az, pkt = parts[0]
        else:  # a return-mode change inside the batch: merge back into packet order
            pkt = np.concatenate([p[3] for p in parts])
            order = np.argsort(pkt, kind='stable')
            pts = np.empty(pkt.size, POINT_DTYPE)  # (np.concatenate would drop the padding)
            pts[:] = np.concatenate([p[0].view(_POINT_WORDS) for p in parts])[order].view(
                POINT_DTYPE)
            t_ns = np.concatenate([p[1] for p in parts])[order]
            az = np.concatenate([p[2] for p in parts])[order]
            pkt = pkt[order]
        info['n_points'] = np.bincount(pkt, minlength=n)
        return DecodedPackets(pts, t_ns, pkt, info, stamp0, az)

    # --- internals ---------------------------------------------------------------------------
    def _decode_group(self, payloads: np.ndarray, idx: np.ndarray | None,
                      stamps_ns: np.ndarray, stamp0: int, info: np.ndarray,
                      dual: bool, point_time: bool) -> tuple[np.ndarray, ...]:
        """Decode the packets ``idx`` (None: all) that share one return layout."""
        lay = self._layouts[dual]
        rows = payloads if idx is None else payloads[idx]  # a plain row gather of bytes
        n = rows.shape[0]
        raw = rows.view(PACKET_DTYPE).reshape(n)
        blocks = raw['blocks']
        # Dense copies in slot order, aligned (numpy's unaligned strided reads are slow; one
        # copy each, then a column permutation in dual mode).
        dist = blocks['channels']['distance'].reshape(n, _SLOTS)
        refl = blocks['channels']['reflectivity'].reshape(n, _SLOTS)
        if dual:
            dist, refl = dist[:, lay.block_slot], refl[:, lay.block_slot]
        # range test on the raw distances (uint16 wrap-around sends d < min up)
        keep = np.subtract(dist, self._min_raw, dtype=np.uint16) <= self._span_raw
        if dual and self.cfg.drop_identical_second_return:
            d2, r2 = dist.reshape(n, _SLOTS // 2, 2), refl.reshape(n, _SLOTS // 2, 2)
            same = (d2[..., 1] == d2[..., 0]) & (r2[..., 1] == r2[..., 0])
            keep.reshape(n, _SLOTS // 2, 2)[..., 1] &= ~same
        # Azimuth of each firing and its gap to the next firing (0.01 deg). The last one reuses
        # the previous gap (the next packet is not at hand, as in the manual's example).
        az = blocks['azimuth'][:, lay.block_of_firing].astype(np.float32)  # (n, F)
        gap = np.empty_like(az)
        np.subtract(az[:, 1:], az[:, :-1], out=gap[:, :-1])
        gap[:, :-1] %= np.float32(36000.0)
        gap[:, -1] = gap[:, -2]
        # A gap above 3 deg is no rotation rate the sensor has (1200 rpm: 0.8 deg per block):
        # an inconsistent azimuth, not a reason to smear points over the circle.
        gap[gap > np.float32(300.0)] = 0.0
        span = gap[:, -1] * _CHANNEL_FRACTION[-1] + (az[:, -1] - az[:, 0]) % np.float32(36000.0)
        if idx is None:
            info['azimuth_span_deg'] = span * np.float32(vlp16.AZIMUTH_RESOLUTION_DEG)
        else:
            info['azimuth_span_deg'][idx] = span * np.float32(vlp16.AZIMUTH_RESOLUTION_DEG)
        # Per-slot azimuth in steps of 0.001 deg, in [0, 363000).
        az *= np.float32(_STEPS_PER_CDEG)
        gap *= np.float32(_STEPS_PER_CDEG)
        slot_az = (az[:, :, None] + gap[:, :, None] * lay.frac).reshape(n, _SLOTS)
        if self._fov is not None:
            a = slot_az % np.float32(360000.0)
            lo, hi = self._fov[0] * 1000.0, self._fov[1] * 1000.0
            keep &= (a >= lo) & (a <= hi) if lo <= hi else (a >= lo) | (a <= hi)
        # (intp indices: numpy converts any other index dtype in every gather)
        ids = np.flatnonzero(keep)
        p_i, s_i = np.divmod(ids, _SLOTS)
        m = ids.size
        words = np.empty((m, 6), np.float32)  # the POINT_DTYPE record as 6 words
        # x = d xy_scale cos(a), y = d xy_scale sin(-a); d * (xy_scale + i z_scale) in one
        # pass. (numpy's float32 cos/sin are SIMD: faster than a table gather, and exact.)
        a_lut = slot_az.reshape(-1)[ids]
        neg = a_lut * _STEP_TO_NEG_RAD
        dxz = lay.scale[s_i]
        dxz *= dist.reshape(-1)[ids]
        xy = dxz.real
        np.multiply(xy, np.cos(neg), out=words[:, 0])
        np.multiply(xy, np.sin(neg), out=words[:, 1])
        np.add(dxz.imag, lay.z_offset[s_i], out=words[:, 2])
        r = refl.reshape(-1)[ids]
        words[:, 3] = r
        ints = words.view(np.uint32)
        if dual:
            ints[:, 4] = lay.ring_return[s_i]  # last / strongest
            # a second return weaker than the first (the slot before: the last return was the
            # strongest) is the second strongest
            sec = np.flatnonzero(s_i & 1)
            if sec.size:
                sec = sec[r[sec] < refl.reshape(-1)[ids[sec] - 1]]
                ints[sec, 4] = lay.ring_return[s_i[sec] + _SLOTS]
        else:
            last = raw['return_mode'] == vlp16.RETURN_MODE_LAST
            if last.all() or not last.any():
                ints[:, 4] = lay.ring_return[s_i + (_SLOTS if last[0] else 0)]
            else:
                ints[:, 4] = lay.ring_return[s_i + last[p_i] * _SLOTS]
        pkt = p_i if idx is None else idx[p_i]
        t_ns = stamps_ns[pkt]
        pkt = pkt.astype(np.int32)  # (point_packet)
        t_ns += lay.offset_ns[s_i]
        if point_time:
            np.multiply(t_ns - stamp0, 1e-9, out=words[:, 5], casting='unsafe')
        return words.view(POINT_DTYPE).reshape(m), t_ns, a_lut, pkt


_SLOTS = vlp16.BLOCKS_PER_PACKET * vlp16.CHANNELS_PER_BLOCK  # 384 values per packet
_POINT_WORDS = np.dtype((np.void, POINT_DTYPE.itemsize))  # a record as opaque bytes


def _u16_at(flat: np.ndarray) -> np.ndarray:
    """A little-endian uint16 view starting at every byte of ``flat`` (unaligned)."""
    return np.ndarray((flat.size - 1,), '<u2', flat, 0, (1,))


class _Layout:
    """Per-slot constants of one return layout (slots: a packet's 384 values, firing order)."""

    def __init__(self, dual: bool, vertical_offset_correction: bool) -> None:
        slots = np.arange(_SLOTS)
        cpb = vlp16.CHANNELS_PER_BLOCK
        if dual:  # (6 firings, 32 channels, 2 returns): block = 2 * firing + return
            per_firing = 2 * cpb
            firing, chan, ret = slots // per_firing, (slots % per_firing) // 2, slots % 2
            block = 2 * firing + ret
            self.block_of_firing = np.arange(0, vlp16.BLOCKS_PER_PACKET, 2)
        else:  # (12 firings, 32 channels)
            per_firing = cpb
            firing, chan, ret = slots // per_firing, slots % per_firing, np.zeros_like(slots)
            block = firing
            self.block_of_firing = np.arange(vlp16.BLOCKS_PER_PACKET)
        laser = chan % vlp16.LASERS
        res = vlp16.DISTANCE_RESOLUTION_M
        elev = np.deg2rad(vlp16.LASER_ELEVATION_DEG)[laser]
        zoff = (vlp16.LASER_VERTICAL_CORRECTION_MM * 1e-3)[laser] \
            if vertical_offset_correction else np.zeros(slots.size)
        self.frac = _CHANNEL_FRACTION[chan[:per_firing]].astype(np.float32)  # (per_firing,)
        self.block_slot = (block * cpb + chan).astype(np.intp)  # block-order index of a slot
        # xy and z per raw distance unit, as one complex (xy + i z): one gather gives both
        self.scale = (res * np.cos(elev) + 1j * res * np.sin(elev)).astype(np.complex64)
        self.z_offset = zoff.astype(np.float32)
        ring = vlp16.LASER_RING[laser].astype(np.uint32)
        # ring | return_type << 16 (the pad byte zero), indexed by slot + 384 * variant:
        # single: variant 0 strongest / 1 last; dual: variant 1 when the second is weaker.
        if dual:
            first = ring | (RETURN_LAST << 16)
            rt = np.concatenate([np.where(ret == 0, first, ring | (RETURN_STRONGEST << 16)),
                                 np.where(ret == 0, first,
                                          ring | (RETURN_SECOND_STRONGEST << 16))])
        else:
            rt = np.concatenate([ring | (RETURN_STRONGEST << 16), ring | (RETURN_LAST << 16)])
        self.ring_return = rt.astype(np.uint32)
        self.offset_ns = np.rint((firing * _BLOCK_US + _CHANNEL_OFFSET_US[chan]) * 1e3
                                 ).astype(np.int64)
