"""The worker registry YAML: the shipped file, several tags per worker, bad entries named."""

from __future__ import annotations

import pytest
from ros_cw_safety.ble.ibeacon import encode_ibeacon
from ros_cw_safety.ble.ranging import RangingConfig
from ros_cw_safety.ble.registry import WorkerRegistry
from ros_cw_safety.ble.sightings import SightingProcessor
from ros_cw_safety.errors import ConfigError
from ros_harness import REPO

UUID = '6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01'


def test_shipped_registry_has_eight_workers_with_two_tags_and_watanabes_calibration() -> None:
    reg = WorkerRegistry.load(REPO / 'config' / 'workers.yaml')
    assert len(reg) == 8
    w = reg.lookup(f'{UUID}/100/4')
    assert (w.worker_id, w.name, w.role, w.tx_power_dbm) == ('w4', 'Watanabe', 'pipe layer',
                                                               -61.0)
    assert reg.lookup(f'{UUID}/101/4') is w  # his second tag
    assert [b.key for b in w.beacons] == [f'{UUID}/100/4', f'{UUID}/101/4']
    # calibration is per tag: the second one has none
    assert reg.beacon(f'{UUID}/100/4').tx_power_dbm == -61.0
    assert reg.beacon(f'{UUID}/101/4').tx_power_dbm is None
    assert reg.lookup(f'{UUID}/100/1').tx_power_dbm is None
    assert reg.lookup(f'{UUID}/100/99') is None
    assert reg.lookup(f'{UUID.upper()}/100/1') is None  # keys are the contract's lower case


def test_one_beacon_and_a_list_of_beacons_both_register_a_worker() -> None:
    reg = WorkerRegistry.from_mapping({'workers': [
        {'worker_id': 'w1', 'name': 'A', 'beacon': {'uuid': UUID, 'major': 1, 'minor': 1}},
        {'worker_id': 'w2', 'name': 'B', 'beacons': [
            {'uuid': UUID, 'major': 1, 'minor': 2},
            {'uuid': UUID, 'major': 2, 'minor': 2, 'tx_power_dbm': -65}]}]})
    assert len(reg) == 2 and [w.worker_id for w in reg] == ['w1', 'w2']
    assert reg.lookup(f'{UUID}/1/1').beacons == reg.lookup(f'{UUID}/1/1').beacons[:1]
    w2 = reg.lookup(f'{UUID}/2/2')
    assert w2.worker_id == 'w2' and w2.beacon == f'{UUID}/1/2'  # the first is his primary
    assert reg.beacon(f'{UUID}/2/2').tx_power_dbm == -65.0


def test_a_tags_own_calibration_ranges_its_sightings() -> None:
    reg = WorkerRegistry.from_mapping({'workers': [{'worker_id': 'w1', 'name': 'A', 'beacons': [
        {'uuid': UUID, 'major': 1, 'minor': 1, 'tx_power_dbm': -59},
        {'uuid': UUID, 'major': 2, 'minor': 1}]}]})
    proc = SightingProcessor(reg, RangingConfig())
    s1 = proc.process(10**9, 'AA', -70, {0x004C: encode_ibeacon(UUID, 1, 1, -60)})
    s2 = proc.process(10**9, 'BB', -70, {0x004C: encode_ibeacon(UUID, 2, 1, -60)})
    assert (s1.worker_id, s2.worker_id) == ('w1', 'w1')
    assert (s1.tx_power_dbm, s2.tx_power_dbm) == (-59.0, -63.0)  # the other: the default


def _one(**beacon):
    return {'workers': [{'worker_id': 'w1', 'name': 'A', 'beacon': beacon}]}


@pytest.mark.parametrize(('data', 'match'), [
    (_one(uuid='nope', major=1, minor=1), r'workers\[0\]\.beacon\.uuid'),
    (_one(uuid=UUID, major=70000, minor=1), r'beacon\.major'),
    (_one(uuid=UUID, major=1, minor=1, tx_power_dbm='x'), 'tx_power_dbm'),
    (_one(uuid=UUID, major=1, minor=1, colour='red'), 'colour: unknown key'),
    ({'workers': [{'worker_id': 'w1', 'name': 'A', 'beacon': {'uuid': UUID, 'major': 1,
                                                               'minor': 1}},
                  {'worker_id': 'w2', 'name': 'B', 'beacon': {'uuid': UUID, 'major': 1,
                                                               'minor': 1}}]},
     'registered twice'),
    ([1, 2], 'expected a mapping'),
    # one tag on two people: its sightings could name either
    ({'workers': [{'worker_id': 'w1', 'name': 'A', 'beacons': [
        {'uuid': UUID, 'major': 1, 'minor': 1}, {'uuid': UUID, 'major': 2, 'minor': 1}]},
                  {'worker_id': 'w2', 'name': 'B', 'beacons': [
        {'uuid': UUID, 'major': 1, 'minor': 2}, {'uuid': UUID, 'major': 2, 'minor': 1}]}]},
     r"beacon .*/2/1 is registered twice \(workers 'w1' and 'w2'\)"),
    ({'workers': [{'worker_id': 'w1', 'name': 'A', 'beacons': [
        {'uuid': UUID, 'major': 1, 'minor': 1}, {'uuid': UUID, 'major': 1, 'minor': 1}]}]},
     r"registered twice \(worker 'w1'\)"),
    ({'workers': [{'worker_id': 'w1', 'name': 'A', 'beacons': [
        {'uuid': UUID, 'major': 1, 'minor': 1}, {'uuid': 'nope', 'major': 1, 'minor': 2}]}]},
     r'workers\[0\]\.beacons\[1\]\.uuid: not a UUID'),
    ({'workers': [{'worker_id': 'w1', 'name': 'A', 'beacons': []}]}, 'non-empty list'),
    ({'workers': [{'worker_id': 'w1', 'name': 'A'}]}, '"beacon" .* or "beacons"'),
    ({'workers': [{'worker_id': 'w1', 'name': 'A', 'beacon': {'uuid': UUID, 'major': 1,
                                                               'minor': 1},
                   'beacons': [{'uuid': UUID, 'major': 1, 'minor': 2}]}]}, 'not both'),
])
def test_bad_registry_entries_are_config_errors_naming_the_key(data, match) -> None:
    with pytest.raises(ConfigError, match=match):
        WorkerRegistry.from_mapping(data)


def test_unreadable_registry_file_is_a_config_error(tmp_path) -> None:
    with pytest.raises(ConfigError, match='cannot read'):
        WorkerRegistry.load(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('workers: [')
    with pytest.raises(ConfigError, match='invalid YAML'):
        WorkerRegistry.load(bad)
