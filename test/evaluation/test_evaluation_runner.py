"""The eval runner's pure parts: the per-run bring-up, CPU accounting from /proc."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from ros_cw_safety.bringup.config import parse_bringup
from ros_cw_safety.evaluation import runner
from ros_cw_safety.rosenv import config_dir


def _graph() -> dict:
    return yaml.safe_load((config_dir() / 'sim_graph.yaml').read_text())


def test_the_shipped_simulated_graph_is_a_valid_bringup_file() -> None:
    cfg = parse_bringup(_graph(), 'sim_graph.yaml')
    names = {n.name for n in cfg.nodes}
    assert {'sim', 'vlp16_driver', 'extraction', 'tracker', 'geofence'} <= names


def test_plan_gives_each_run_its_own_ports_socket_and_simulator_arguments(tmp_path) -> None:
    plan = runner.plan_graph(_graph(), scenario='fixed_site', duration_s=12.0,
                             truth_path=tmp_path / 't.jsonl', driver_port=40001,
                             ble_endpoint='127.0.0.1:40002', bus_socket='/tmp/x/b.sock',
                             exists=lambda m: True)
    text = yaml.safe_dump(plan.bringup)
    assert '2368' not in text and '47110' not in text and 'cw_safety_sim_bluez' not in text
    assert plan.bringup['nodes']['vlp16_driver']['ros__parameters']['port'] == 40001
    assert plan.bringup['nodes']['ble_scanner']['env']['DBUS_SYSTEM_BUS_ADDRESS'] == \
        'unix:path=/tmp/x/b.sock'
    assert plan.bringup['nodes']['fake_bluez']['command'][0] == sys.executable
    assert 'sim' not in plan.bringup['nodes']
    cmd = plan.sim_command
    assert cmd[:3] == [sys.executable, '-m', 'ros_cw_safety.cli']
    assert cmd[cmd.index('--scenario') + 1] == 'fixed_site'
    assert cmd[cmd.index('--duration') + 1] == '12'
    assert cmd[cmd.index('--truth') + 1] == str(tmp_path / 't.jsonl')
    assert cmd[cmd.index('--udp') + 1] == '127.0.0.1:40001'
    assert cmd[cmd.index('--beacons-udp') + 1] == '127.0.0.1:40002'
    parse_bringup(plan.bringup, 'plan')  # still a valid bring-up file


def test_plan_leaves_out_nodes_that_are_not_built_and_their_helpers(tmp_path) -> None:
    built = {'ros_cw_safety.sim.command', 'ros_cw_safety.nodes.vlp16_driver',
             'ros_cw_safety.nodes.extraction', 'ros_cw_safety.ble.fake_bluez'}
    plan = runner.plan_graph(_graph(), scenario='x', duration_s=None, truth_path=tmp_path / 't',
                             driver_port=1, ble_endpoint='127.0.0.1:2', bus_socket='/s',
                             exists=built.__contains__)
    assert plan.nodes == ['vlp16_driver', 'extraction']
    assert 'fake_bluez' in plan.left_out and 'ble_scanner' in plan.left_out
    assert '--duration' not in plan.sim_command


def test_plan_refuses_a_graph_without_the_simulator(tmp_path) -> None:
    with pytest.raises(runner.EvalError, match='simulator'):
        runner.plan_graph(_graph(), scenario='x', duration_s=1.0, truth_path=tmp_path / 't',
                          driver_port=1, ble_endpoint='127.0.0.1:2', bus_socket='/s',
                          exists=lambda m: m != 'ros_cw_safety.sim.command')


def test_set_option_replaces_appends_and_sets_flags() -> None:
    assert runner.set_option(['a', '--x', '1'], '--x', '2') == ['a', '--x', '2']
    assert runner.set_option(['a'], '--x', '2') == ['a', '--x', '2']
    assert runner.set_option(['a'], '--fast', None) == ['a', '--fast']


def test_cpu_meter_charges_busy_children_by_node_name() -> None:
    busy = ('import time\nt=time.process_time()\nwhile time.process_time()-t<0.4: pass\n'
            'time.sleep(5)')
    procs = [subprocess.Popen([sys.executable, '-c', busy, '--ros-args', '-r', f'__node:={n}'])
             for n in ('alpha', 'beta')]
    try:
        meter = runner.CpuMeter(os.getpid())
        meter.start()
        time.sleep(1.2)
        meter.sample()
        cpu = meter.per_name()
        assert 0.1 < cpu['alpha'] < 0.6
        assert 0.1 < cpu['beta'] < 0.6
    finally:
        for p in procs:
            p.kill()
            p.wait()


def test_proc_cpu_of_a_missing_process_is_none() -> None:
    assert runner.proc_cpu_s(2 ** 22 + 12345) is None
    assert runner.proc_cpu_s(os.getpid()) > 0.0


def test_domains_are_held_until_released() -> None:
    a, lock_a = runner.allocate_domain()
    b, lock_b = runner.allocate_domain()
    try:
        assert a != b and 200 <= a <= 232 and 200 <= b <= 232
    finally:
        lock_a.close()
        lock_b.close()
    assert Path('/tmp/cw_safety_test_domains').is_dir()


def test_scenario_parameters_follow_the_mounting() -> None:
    fixed = runner.scenario_parameters('fixed_site')
    assert fixed['extraction']['ground']['sensor_height_m'] == pytest.approx(1.3)
    assert fixed['extraction']['machine']['on_machine'] is False
    assert fixed['extraction']['background']['mode'] == 'fixed'
    swing = runner.scenario_parameters('backhoe_swing')
    assert swing['extraction']['machine']['on_machine'] is True
    assert swing['extraction']['background']['mode'] == 'odometry'
    assert fixed['odometry']['odometry']['fixed_mount'] is True
    assert swing['odometry']['odometry']['fixed_mount'] is False
    # the cab roof's front-left corner (scenario sensor x 0.8, y 0.9 in the upper structure)
    assert swing['geofence']['machine']['sensor_offset_x_m'] == pytest.approx(0.8)
    assert swing['geofence']['machine']['sensor_offset_y_m'] == pytest.approx(0.9)
    # the hall's own zones file (it declares where the sensor stands in the hall plan)
    hall = runner.scenario_parameters('elevator_hall')
    assert hall['geofence'] == {'zones_file': 'zones_elevator_hall.yaml'}


def test_the_bringup_file_wins_over_scenario_parameters(tmp_path) -> None:
    graph = _graph()
    graph['nodes']['extraction']['ros__parameters'] = {'ground': {'sensor_height_m': 2.5}}
    plan = runner.plan_graph(graph, scenario='x', duration_s=1.0, truth_path=tmp_path / 't',
                             driver_port=1, ble_endpoint='127.0.0.1:2', bus_socket='/s',
                             exists=lambda m: True)
    runner.apply_parameters(plan, {'extraction': {'ground': {'sensor_height_m': 1.3,
                                                             'seed_band_m': 0.2}}})
    ground = plan.bringup['nodes']['extraction']['ros__parameters']['ground']
    assert ground == {'sensor_height_m': 2.5, 'seed_band_m': 0.2}


def test_a_scenario_with_its_own_zones_file_gets_it() -> None:
    assert runner.scenario_parameters('elevator_hall')['geofence']['zones_file'] == \
        'zones_elevator_hall.yaml'
    assert 'zones_file' not in runner.scenario_parameters('fixed_site')['geofence']
