"""
Apple iBeacon advertisement parsing (pure).

An iBeacon is manufacturer-specific data of company 0x004C (Apple) whose payload is::

    0x02 0x15 | 16-byte proximity UUID | major (u16 BE) | minor (u16 BE) | measured power (i8)

``0x02`` is the iBeacon type and ``0x15`` (21) the length of what follows. Everything else is
another company's or another Apple format and is ignored cheaply; an Apple payload that starts
like an iBeacon but is cut short or has a wrong length is *malformed*: counted, never raised.
"""

from __future__ import annotations

import enum
import struct
import uuid as uuid_mod
from dataclasses import dataclass
from typing import Mapping

APPLE_COMPANY_ID = 0x004C
IBEACON_TYPE = 0x02
IBEACON_LENGTH = 0x15
IBEACON_PREFIX = bytes([IBEACON_TYPE, IBEACON_LENGTH])
_PAYLOAD_LEN = 2 + IBEACON_LENGTH  # 23 bytes
_BODY = struct.Struct('>16sHHb')


class AdvertKind(enum.Enum):
    """What an advertisement's manufacturer data turned out to be."""

    IBEACON = 'ibeacon'
    OTHER = 'other'  # not Apple, or an Apple format other than iBeacon
    MALFORMED = 'malformed'  # Apple iBeacon type byte with a wrong length or truncated


@dataclass(frozen=True)
class IBeacon:
    """One decoded iBeacon frame."""

    uuid: str  # lower-case, dashed
    major: int
    minor: int
    measured_power_dbm: int  # the beacon's own calibrated RSSI at 1 m

    @property
    def key(self) -> str:
        """The contract's beacon id '<uuid>/<major>/<minor>'."""
        return f'{self.uuid}/{self.major}/{self.minor}'


@dataclass(frozen=True)
class ParseResult:
    """Outcome of parsing one advertisement: a beacon only when ``kind`` is IBEACON."""

    kind: AdvertKind
    beacon: IBeacon | None = None
    reason: str = ''


_OTHER = ParseResult(AdvertKind.OTHER)


def parse_apple_payload(payload: bytes) -> ParseResult:
    """Parse the payload of company 0x004C (company id already stripped)."""
    if len(payload) < 1 or payload[0] != IBEACON_TYPE:
        return _OTHER  # AirDrop, Find My, Continuity...: not ours
    if len(payload) < 2:
        return ParseResult(AdvertKind.MALFORMED, reason='truncated before length byte')
    if payload[1] != IBEACON_LENGTH:
        return ParseResult(AdvertKind.MALFORMED, reason=f'length byte {payload[1]:#04x}')
    if len(payload) != _PAYLOAD_LEN:
        return ParseResult(
            AdvertKind.MALFORMED, reason=f'{len(payload)} bytes, expected {_PAYLOAD_LEN}'
        )
    raw_uuid, major, minor, power = _BODY.unpack_from(payload, 2)
    beacon = IBeacon(str(uuid_mod.UUID(bytes=raw_uuid)), major, minor, power)
    return ParseResult(AdvertKind.IBEACON, beacon)


def parse_manufacturer_data(manufacturer_data: Mapping[int, bytes]) -> ParseResult:
    """
    Classify the manufacturer data of one advertisement (company id -> payload).

    Never raises: anything unexpected (wrong types included) is OTHER or MALFORMED.
    """
    try:
        payload = manufacturer_data.get(APPLE_COMPANY_ID)
    except (AttributeError, TypeError):
        return ParseResult(AdvertKind.MALFORMED, reason='manufacturer data is not a mapping')
    if payload is None:
        return _OTHER
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        return ParseResult(AdvertKind.MALFORMED, reason='payload is not bytes')
    return parse_apple_payload(bytes(payload))


def encode_ibeacon(uuid: str, major: int, minor: int, measured_power_dbm: int) -> bytes:
    """The Apple payload of an iBeacon (for the fake BlueZ, the simulator and tests)."""
    return IBEACON_PREFIX + _BODY.pack(
        uuid_mod.UUID(uuid).bytes, major, minor, measured_power_dbm
    )
