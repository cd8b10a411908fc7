"""iBeacon manufacturer data parsing: valid, truncated, other companies, random bytes."""

from __future__ import annotations

import uuid

from hypothesis import given
from hypothesis import strategies as st
from ros_cw_safety.ble.ibeacon import (
    APPLE_COMPANY_ID,
    AdvertKind,
    encode_ibeacon,
    parse_apple_payload,
    parse_manufacturer_data,
)

UUID = '6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01'


def test_valid_ibeacon_decodes_uuid_major_minor_and_signed_measured_power() -> None:
    raw = bytes.fromhex('0215' + UUID.replace('-', '') + '0064' + '0102' + 'c1')
    res = parse_manufacturer_data({APPLE_COMPANY_ID: raw})
    assert res.kind is AdvertKind.IBEACON
    b = res.beacon
    assert (b.uuid, b.major, b.minor, b.measured_power_dbm) == (UUID, 100, 258, -63)
    assert b.key == f'{UUID}/100/258'


def test_major_and_minor_are_big_endian_full_range() -> None:
    res = parse_manufacturer_data({0x004C: encode_ibeacon(UUID, 0xFFFF, 0x0100, 127)})
    assert (res.beacon.major, res.beacon.minor, res.beacon.measured_power_dbm) == (
        65535, 256, 127)


def test_truncated_or_wrong_length_ibeacon_is_malformed_not_raised() -> None:
    full = encode_ibeacon(UUID, 1, 2, -59)
    for n in range(2, len(full)):
        assert parse_apple_payload(full[:n]).kind is AdvertKind.MALFORMED
    assert parse_apple_payload(full + b'\x00').kind is AdvertKind.MALFORMED
    assert parse_apple_payload(b'\x02').kind is AdvertKind.MALFORMED
    assert parse_apple_payload(b'\x02\x14' + full[2:]).kind is AdvertKind.MALFORMED


def test_other_companies_and_other_apple_formats_are_ignored() -> None:
    ib = encode_ibeacon(UUID, 1, 2, -59)
    assert parse_manufacturer_data({0x0006: ib}).kind is AdvertKind.OTHER  # Microsoft
    assert parse_manufacturer_data({}).kind is AdvertKind.OTHER
    assert parse_apple_payload(b'\x10\x05\x01\x18\x00\x00\x00').kind is AdvertKind.OTHER
    assert parse_apple_payload(b'').kind is AdvertKind.OTHER
    res = parse_manufacturer_data({0x0006: b'\x01', APPLE_COMPANY_ID: ib})
    assert res.kind is AdvertKind.IBEACON


def test_non_mapping_and_non_bytes_inputs_are_malformed() -> None:
    assert parse_manufacturer_data(None).kind is AdvertKind.MALFORMED  # type: ignore[arg-type]
    assert parse_manufacturer_data({0x004C: 'text'}).kind is AdvertKind.MALFORMED


@given(st.dictionaries(st.integers(0, 0xFFFF), st.binary(max_size=40), max_size=4))
def test_random_manufacturer_data_never_raises_and_only_exact_frames_decode(md) -> None:
    res = parse_manufacturer_data(md)
    payload = md.get(APPLE_COMPANY_ID)
    if res.kind is AdvertKind.IBEACON:
        assert payload is not None and len(payload) == 23 and payload[:2] == b'\x02\x15'
        assert str(uuid.UUID(res.beacon.uuid)) == res.beacon.uuid
        assert encode_ibeacon(res.beacon.uuid, res.beacon.major, res.beacon.minor,
                              res.beacon.measured_power_dbm) == payload


@given(st.uuids(), st.integers(0, 65535), st.integers(0, 65535), st.integers(-128, 127))
def test_encode_then_parse_round_trips(u, major, minor, power) -> None:
    b = parse_apple_payload(encode_ibeacon(str(u), major, minor, power)).beacon
    assert (b.uuid, b.major, b.minor, b.measured_power_dbm) == (str(u), major, minor, power)
