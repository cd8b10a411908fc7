"""The worker registry YAML: the shipped file loads; bad entries are named."""

from __future__ import annotations

import pytest
from ros_cw_safety.ble.registry import WorkerRegistry
from ros_cw_safety.errors import ConfigError
from ros_harness import REPO

UUID = '6f1c2a10-4b6e-4c3a-9a51-0d3e8f2b7c01'


def test_shipped_registry_has_eight_workers_with_watanabes_calibration() -> None:
    reg = WorkerRegistry.load(REPO / 'config' / 'workers.yaml')
    assert len(reg) == 8
    w = reg.lookup(f'{UUID}/100/4')
    assert (w.worker_id, w.name, w.role, w.tx_power_dbm) == ('w4', 'Watanabe', 'pipe layer',
                                                               -61.0)
    assert reg.lookup(f'{UUID}/100/1').tx_power_dbm is None
    assert reg.lookup(f'{UUID}/100/99') is None
    assert reg.lookup(f'{UUID.upper()}/100/1') is None  # keys are the contract's lower case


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
