"""The bring-up file is validated with errors that name the key."""

from __future__ import annotations

import pytest
from ros_cw_safety.bringup.config import load_bringup, parse_bringup
from ros_cw_safety.bringup.supervisor import node_command
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.rosenv import config_dir, ros_environment


def test_shipped_site_config_is_valid() -> None:
    cfg = load_bringup(config_dir() / 'site.yaml')
    assert cfg.nodes, 'site.yaml starts no node'
    assert cfg.discovery_range == 'localhost'


def test_node_command_carries_name_namespace_remaps_and_sim_time(tmp_path) -> None:
    cfg = parse_bringup({'nodes': {'drv': {
        'executable': 'vlp16_driver', 'namespace': 'machine1',
        'remaps': {'velodyne_points': 'points'}, 'ros__parameters': {'port': 2368}}}})
    spec = cfg.nodes[0]
    cmd = node_command(spec, tmp_path / 'p.yaml', use_sim_time=True)
    assert cmd[1:3] == ['-m', 'ros_cw_safety.nodes.vlp16_driver']
    joined = ' '.join(cmd)
    for part in ('__node:=drv', '__ns:=/machine1', 'velodyne_points:=points',
                 'use_sim_time:=true', f'--params-file {tmp_path / "p.yaml"}'):
        assert part in joined


def test_disabled_nodes_are_left_out() -> None:
    cfg = parse_bringup({'nodes': {
        'a': {'executable': 'tracker'}, 'b': {'executable': 'geofence', 'enabled': False}}})
    assert [n.name for n in cfg.nodes] == ['a']


@pytest.mark.parametrize(
    ('data', 'match'),
    [
        ({'nodes': {'a': {'executable': 'x', 'colour': 1}}}, r'nodes\.a\.colour: unknown key'),
        ({'nodes': {'a': {}}}, r'nodes\.a: give exactly one of'),
        ({'nodes': {'a': {'executable': 'x', 'restart': 'sometimes'}}}, r'nodes\.a\.restart'),
        ({'bringup': {'domain_id': 300}, 'nodes': {'a': {'executable': 'x'}}},
         r'bringup\.domain_id: expected 0\.\.232'),
        ({'bringup': {'discovery_range': 'world'}, 'nodes': {'a': {'executable': 'x'}}},
         r'bringup\.discovery_range'),
        ({'bringup': {'speed': 1}, 'nodes': {'a': {'executable': 'x'}}},
         r'bringup\.speed: unknown key'),
        ({'nodes': {}}, r'nodes: expected a non-empty mapping'),
        ({'nodes': {'a': {'executable': 'x', 'enabled': False}}}, r'every node is disabled'),
        ({'nodez': {}}, r"unknown top-level key 'nodez'"),
    ],
)
def test_invalid_bringup_files_are_refused_by_key(data, match) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_bringup(data)


def test_missing_and_broken_files_are_clear_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match='cannot read bring-up file'):
        load_bringup(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('nodes: [unclosed')
    with pytest.raises(ConfigError, match='invalid YAML'):
        load_bringup(bad)


def test_ros_environment_is_private_and_uses_the_big_shm_profile() -> None:
    env = ros_environment(117, 'localhost', base={'ROS_LOCALHOST_ONLY': '1'})
    assert env['ROS_DOMAIN_ID'] == '117'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_LOCALHOST_ONLY' not in env
    profile = open(env['FASTRTPS_DEFAULT_PROFILES_FILE']).read()
    assert '<segment_size>8388608</segment_size>' in profile
    with pytest.raises(ConfigError, match='domain_id'):
        ros_environment(999)


def test_commands_run_in_the_bringups_own_python(tmp_path) -> None:
    import sys

    cfg = parse_bringup({'nodes': {
        'sim': {'command': ['cw-safety', 'sim', '--scenario', 'fixed_site']},
        'fake': {'command': ['python', '-m', 'ros_cw_safety.ble.fake_bluez']},
        'other': {'command': ['dbus-daemon', '--session']}}})
    cmds = {spec.name: node_command(spec, None, False) for spec in cfg.nodes}
    assert cmds['sim'][:3] == [sys.executable, '-m', 'ros_cw_safety.cli']
    assert cmds['fake'][0] == sys.executable
    assert cmds['other'] == ['dbus-daemon', '--session']
