"""A small VLP-16 packet encoder for edge-case tests (independent of the simulator's)."""

from __future__ import annotations

import struct

import numpy as np

FLAG = b'\xff\xee'
STRONGEST, LAST, DUAL = 0x37, 0x38, 0x39


def packet(azimuths_cdeg, distances_raw=None, reflectivity=None, timestamp_us=0,
           mode=STRONGEST, product=0x22, flags=None) -> bytes:
    """One 1206-byte data packet: 12 block azimuths (0.01 deg), (12, 32) raw distances."""
    dist = np.zeros((12, 32), np.int64) if distances_raw is None else np.asarray(distances_raw)
    refl = np.full((12, 32), 10) if reflectivity is None else np.asarray(reflectivity)
    out = bytearray()
    for b in range(12):
        out += FLAG if flags is None else flags[b]
        out += struct.pack('<H', int(azimuths_cdeg[b]) % 65536)
        for c in range(32):
            out += struct.pack('<HB', int(dist[b, c]), int(refl[b, c]))
    out += struct.pack('<IBB', int(timestamp_us) % 2**32, mode, product)
    assert len(out) == 1206
    return bytes(out)


def stream(n_packets: int, rpm: float = 600.0, start_deg: float = 0.0, t0_us: int = 0,
           distance_m: float = 10.0, dual: bool = False):
    """Consecutive packets of a sensor turning at ``rpm`` seeing a cylinder at distance_m.

    Returns a list of (payload, sensor_time_us).
    """
    block_us = 110.592
    packet_blocks = 6 if dual else 12  # firings per packet
    deg_per_us = rpm * 6.0 / 1e6
    raw = int(round(distance_m / 0.002))
    out = []
    for i in range(n_packets):
        t = t0_us + i * packet_blocks * block_us
        az = []
        for f in range(packet_blocks):
            a = (start_deg + (t - t0_us + f * block_us) * deg_per_us) % 360.0
            az += [a, a] if dual else [a]
        az_cdeg = [int(round(a * 100)) % 36000 for a in az]
        dist = np.full((12, 32), raw)
        refl = np.full((12, 32), 40)
        if dual:
            dist[1::2] = raw + 100  # a farther last... second return differs
            refl[1::2] = 20
        out.append((packet(az_cdeg, dist, refl, int(round(t)) % 3_600_000_000,
                           DUAL if dual else STRONGEST), int(round(t))))
    return out
