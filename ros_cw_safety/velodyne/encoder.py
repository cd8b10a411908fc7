"""
Byte-exact VLP-16 data-packet encoder (pure numpy, vectorised over packets).

The inverse of the decoder, built on the same constants (:mod:`ros_cw_safety.velodyne.vlp16`).
A data packet is the 1206-byte UDP payload::

    12 x block { uint16 flag 0xEEFF (bytes FF EE), uint16 azimuth [0.01 deg],
                 32 x { uint16 distance [2 mm], uint8 reflectivity } }
    uint32 timestamp [us past the hour], uint8 return mode, uint8 product id

All multi-byte fields are little-endian. In single-return mode block ``b`` holds firing
sequences ``2b`` and ``2b+1`` (lasers 0..15 twice); in dual mode blocks come in pairs sharing one
azimuth and the same two sequences: the even block carries the last return, the odd block the
strongest (or the second strongest when the strongest is also the last).
"""

from __future__ import annotations

import numpy as np
from ros_cw_safety.velodyne import vlp16

CHANNEL_DTYPE = np.dtype([('distance', '<u2'), ('reflectivity', 'u1')])
BLOCK_DTYPE = np.dtype([('flag', '<u2'), ('azimuth', '<u2'),
                        ('channels', CHANNEL_DTYPE, (vlp16.CHANNELS_PER_BLOCK,))])
PACKET_DTYPE = np.dtype([('blocks', BLOCK_DTYPE, (vlp16.BLOCKS_PER_PACKET,)),
                         ('timestamp', '<u4'), ('return_mode', 'u1'), ('product', 'u1')])
assert BLOCK_DTYPE.itemsize == vlp16.BLOCK_SIZE
assert PACKET_DTYPE.itemsize == vlp16.DATA_PACKET_SIZE

US_PER_HOUR = 3_600_000_000


def us_past_hour(stamp_ns: np.ndarray | int) -> np.ndarray:
    """The VLP-16 timestamp field for host times in ns: microseconds past the top of the hour."""
    return (np.asarray(stamp_ns, dtype=np.int64) // 1000 % US_PER_HOUR).astype(np.uint32)


def azimuth_cdeg(azimuth_rad: np.ndarray) -> np.ndarray:
    """Rotor azimuth (rad, any turn) -> packet field, 0.01 degree units in [0, 36000)."""
    a = np.rint(np.degrees(np.asarray(azimuth_rad, dtype=np.float64)) * 100.0).astype(np.int64)
    return (a % 36000).astype(np.uint16)


def distance_units(range_m: np.ndarray) -> np.ndarray:
    """Range in metres (0 = no return) -> 2 mm units (uint16, saturating)."""
    u = np.rint(np.asarray(range_m, dtype=np.float64) / vlp16.DISTANCE_RESOLUTION_M)
    return np.clip(u, 0, 65535).astype(np.uint16)


def encode_packets(azimuth: np.ndarray, distance: np.ndarray, reflectivity: np.ndarray,
                   timestamp_us: np.ndarray, return_mode: int = vlp16.RETURN_MODE_STRONGEST,
                   product: int = vlp16.PRODUCT_VLP16) -> np.ndarray:
    """
    Packets as bytes, (P, 1206) uint8.

    ``azimuth`` (P, 12) uint16 [0.01 deg]; ``distance`` (P, 12, 32) uint16 [2 mm];
    ``reflectivity`` (P, 12, 32) uint8; ``timestamp_us`` (P,) uint32.
    """
    n = len(timestamp_us)
    pkt = np.zeros(n, dtype=PACKET_DTYPE)
    pkt['blocks']['flag'] = vlp16.BLOCK_FLAG
    pkt['blocks']['azimuth'] = azimuth
    pkt['blocks']['channels']['distance'] = distance
    pkt['blocks']['channels']['reflectivity'] = reflectivity
    pkt['timestamp'] = timestamp_us
    pkt['return_mode'] = return_mode
    pkt['product'] = product
    return pkt.view(np.uint8).reshape(n, vlp16.DATA_PACKET_SIZE)


def blocks_single(az_seq: np.ndarray, dist_seq: np.ndarray,
                  refl_seq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Firing sequences -> single-return packet fields.

    ``az_seq`` (S,) uint16 azimuth of each sequence's first firing; ``dist_seq``/``refl_seq``
    (S, 16). S must be a multiple of 24 (two sequences per block, 12 blocks per packet).
    Returns azimuth (P, 12), distance (P, 12, 32), reflectivity (P, 12, 32).
    """
    per = 2 * vlp16.BLOCKS_PER_PACKET
    if len(az_seq) % per:
        raise ValueError(f'need a multiple of {per} firing sequences, got {len(az_seq)}')
    p = len(az_seq) // per
    return (az_seq[0::2].reshape(p, 12), dist_seq.reshape(p, 12, 32),
            refl_seq.reshape(p, 12, 32))


def blocks_dual(az_seq: np.ndarray, last_dist: np.ndarray, last_refl: np.ndarray,
                strong_dist: np.ndarray,
                strong_refl: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Firing sequences -> dual-return packet fields (S a multiple of 12).

    Block pair ``k`` holds sequences ``2k`` and ``2k+1``: block ``2k`` the last returns, block
    ``2k+1`` the strongest (the caller passes the second strongest where they coincide).
    """
    per = vlp16.BLOCKS_PER_PACKET
    if len(az_seq) % per:
        raise ValueError(f'need a multiple of {per} firing sequences, got {len(az_seq)}')
    pairs = len(az_seq) // 2
    p = pairs // 6
    az = np.repeat(az_seq[0::2], 2).reshape(p, 12)
    dist = np.stack([last_dist.reshape(pairs, 32), strong_dist.reshape(pairs, 32)], axis=1)
    refl = np.stack([last_refl.reshape(pairs, 32), strong_refl.reshape(pairs, 32)], axis=1)
    return az, dist.reshape(p, 12, 32), refl.reshape(p, 12, 32)
