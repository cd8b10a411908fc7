"""
VLP-16 position packets (UDP 8308, 512-byte payload): PPS state and the NMEA $GPRMC sentence.

Public API::

    report = decode_position(payload)   # PositionReport or raises PositionPacketError

The packet carries the sensor's timestamp (us past the hour), the PPS status byte
(0 absent, 1 synchronising, 2 locked, 3 error) and the last NMEA sentence from the GPS
receiver, NUL-terminated. The sentence's checksum is verified; an RMC fix gives UTC time,
latitude/longitude in degrees and validity (status 'A').
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from ros_cw_safety.errors import CwSafetyError
from ros_cw_safety.velodyne import vlp16

PPS_STATES = {0: 'absent', 1: 'synchronizing', 2: 'locked', 3: 'error'}


class PositionPacketError(CwSafetyError):
    """A position packet that cannot be decoded (wrong size)."""


@dataclass(frozen=True)
class PositionReport:
    """What one position packet says."""

    sensor_time_us: int
    pps: str  # absent | synchronizing | locked | error | unknown(<byte>)
    nmea: str  # the sentence as sent ('' when none)
    nmea_valid: bool  # checksum present and right
    fix_valid: bool  # RMC status 'A'
    utc_time: str  # hhmmss(.ss) from RMC, '' when none
    date: str  # ddmmyy from RMC
    latitude_deg: float | None
    longitude_deg: float | None


def _nmea_checksum_ok(sentence: str) -> bool:
    if not sentence.startswith('$') or '*' not in sentence:
        return False
    body, _, given = sentence[1:].partition('*')
    calc = 0
    for ch in body.encode('ascii', 'replace'):
        calc ^= ch
    try:
        return int(given[:2], 16) == calc
    except ValueError:
        return False


def _coord(value: str, hemi: str, deg_digits: int) -> float | None:
    try:
        deg = float(value[:deg_digits]) + float(value[deg_digits:]) / 60.0
    except ValueError:
        return None
    return -deg if hemi in ('S', 'W') else deg


def decode_position(payload: bytes) -> PositionReport:
    """Decode one position packet; never raises on content, only on a wrong size."""
    if len(payload) != vlp16.POSITION_PACKET_SIZE:
        msg = f'position packet of {len(payload)} bytes, expected {vlp16.POSITION_PACKET_SIZE}'
        raise PositionPacketError(msg)
    (ts,) = struct.unpack_from('<I', payload, vlp16.POSITION_TIMESTAMP_OFFSET)
    pps_byte = payload[vlp16.POSITION_PPS_OFFSET]
    pps = PPS_STATES.get(pps_byte, f'unknown({pps_byte})')
    raw = payload[vlp16.POSITION_NMEA_OFFSET:vlp16.POSITION_NMEA_OFFSET
                  + vlp16.POSITION_NMEA_LENGTH]
    raw = raw.split(b'\0', 1)[0]
    nmea = raw.decode('ascii', 'replace').strip()
    ok = _nmea_checksum_ok(nmea)
    fields = nmea.split('*', 1)[0].split(',')
    is_rmc = len(fields) >= 10 and fields[0][-3:] == 'RMC'
    fix = is_rmc and ok and fields[2] == 'A'
    lat = _coord(fields[3], fields[4], 2) if is_rmc and ok and fields[3] else None
    lon = _coord(fields[5], fields[6], 3) if is_rmc and ok and fields[5] else None
    return PositionReport(
        sensor_time_us=int(ts), pps=pps, nmea=nmea, nmea_valid=ok, fix_valid=fix,
        utc_time=fields[1] if is_rmc else '', date=fields[9] if is_rmc else '',
        latitude_deg=lat, longitude_deg=lon,
    )
