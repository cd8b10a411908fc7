"""The ble_scanner node against the fake BlueZ, all real processes over D-Bus and DDS."""

from __future__ import annotations

import threading

import pytest
from ble_fixtures import UUID, Beacons, PrivateBus, free_udp_port, start_fake
from diagnostic_msgs.msg import DiagnosticArray
from ros_cw_safety import contract
from ros_cw_safety.ros.diagnostics import ERROR, OK, status_level, values_dict
from ros_harness import NodeProcess, wait_until


@pytest.fixture
def bus(tmp_path):
    b = PrivateBus(tmp_path)
    yield b
    b.stop()


def _scanner(ros_env, bus, tmp_path, **params) -> NodeProcess:
    env = dict(ros_env, DBUS_SYSTEM_BUS_ADDRESS=bus.address)
    p = {'scanner.stall_timeout_s': 3.0, 'scanner.health_check_period_s': 0.2,
         'scanner.backoff_initial_s': 0.2, 'scanner.backoff_max_s': 1.0}
    p.update(params)
    return NodeProcess.node('ble_scanner', env, tmp_path, parameters=p)


class _Feeder:
    """Keeps beacons advertising at 10 Hz in the background (like a tag does)."""

    def __init__(self, beacons: Beacons, minors=(1, 2)) -> None:
        self.beacons, self.minors = beacons, minors
        self.rssi = {m: -70 for m in minors}
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.wait(0.1):
            for m in self.minors:
                self.beacons.send(m, self.rssi[m])

    def stop(self) -> None:
        self._stop.set()
        self._t.join()


def _node_status(diags, pred):
    for arr in list(diags):
        for st in arr.status:
            if st.name == 'ble_scanner' and pred(st):
                return st
    return None


def _sightings(msgs, minor):
    out = []
    for m in list(msgs):
        for st in m.status:
            if st.name == f"beacon/{contract.beacon_key(UUID, 100, minor)}":
                out.append((m, values_dict(st)))
    return out


def test_scanner_publishes_sightings_and_follows_rssi_changes_through_real_bluez_dbus(
        tmp_path, ros_env, probe, processes, bus) -> None:
    port = free_udp_port()
    processes.append(start_fake(bus, port, ros_env, tmp_path))
    sightings = probe.subscribe(contract.TOPIC_SIGHTINGS, DiagnosticArray)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    processes.append(_scanner(ros_env, bus, tmp_path))
    beacons = Beacons(port)
    feeder = _Feeder(beacons)
    try:
        wait_until(lambda: len(_sightings(sightings, 1)) >= 3 and _sightings(sightings, 2),
                   20.0, 'sightings of two beacons')
        msg, kv = _sightings(sightings, 1)[-1]
        assert set(kv) == set(contract.SIGHTING_KEYS)
        assert kv['worker_id'] == 'w1' and kv['known'] == 'true'
        assert kv['rssi_dbm'] == '-70'
        assert float(kv['tx_power_dbm']) == -63.0
        assert float(kv['distance_m']) == pytest.approx(10 ** ((-63 + 70) / 20), rel=1e-3)
        stamp_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert int(kv['stamp_ns']) == stamp_ns
        # w4 has a calibrated TxPower in the registry.
        feeder.rssi[2] = -50
        wait_until(lambda: any(kv['rssi_dbm'] == '-50' for _, kv in _sightings(sightings, 2)),
                   10.0, 'the RSSI change to arrive')
        # Unknown and foreign advertisements are not published as known workers.
        beacons.send(77, -60, major=9)
        beacons.send_raw({'address': 'AA:BB:CC:DD:EE:01', 'rssi': -60,
                          'manufacturer_data': {'76': '0215aa'}})  # truncated iBeacon
        beacons.send_raw({'address': 'AA:BB:CC:DD:EE:02', 'rssi': -60,
                          'manufacturer_data': {'6': '01020304'}})  # Microsoft
        st = wait_until(lambda: _node_status(diags, lambda s: status_level(s) == OK and int(
            values_dict(s).get('malformed_count', 0)) >= 1 and int(
            values_dict(s).get('unknown_beacon_count', 0)) >= 1), 10.0, 'counters on diagnostics')
        assert 'beacon' in st.message

        def beacon_status():
            for arr in list(diags):
                for s in arr.status:
                    if s.name.startswith('ble_scanner/beacon/') and s.name.endswith('/100/1'):
                        return values_dict(s)
            return None

        kv = wait_until(beacon_status, 5.0, 'per-beacon diagnostics')
        assert 5.0 <= float(kv['rate_hz']) <= 12.0
        assert float(kv['last_sighting_age_s']) < 2.0
    finally:
        feeder.stop()
        beacons.close()


def test_bluez_disappearing_is_an_error_and_the_scan_recovers_when_it_returns(
        tmp_path, ros_env, probe, processes, bus) -> None:
    port = free_udp_port()
    fake = start_fake(bus, port, ros_env, tmp_path)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    sightings = probe.subscribe(contract.TOPIC_SIGHTINGS, DiagnosticArray)
    scanner = _scanner(ros_env, bus, tmp_path)
    processes.append(scanner)
    beacons = Beacons(port)
    feeder = _Feeder(beacons, minors=(3,))
    try:
        wait_until(lambda: _sightings(sightings, 3), 20.0, 'first sightings')
        fake.stop()
        n_diag = len(diags)
        st = wait_until(lambda: _node_status(diags[n_diag:], lambda s: status_level(s) == ERROR),
                        10.0, 'ERROR after BlueZ vanished')
        assert 'bluez' in st.message.lower()
        assert scanner.alive()
        fake2 = start_fake(bus, port, ros_env, tmp_path, name='fake_bluez_2')
        processes.append(fake2)
        n_sight = len(sightings)
        wait_until(lambda: _sightings(sightings[n_sight:], 3), 20.0, 'sightings after recovery')
        n_diag = len(diags)
        st = wait_until(lambda: _node_status(diags[n_diag:], lambda s: status_level(s) == OK),
                        10.0, 'OK after recovery')
        assert int(values_dict(st)['restarts']) >= 1
    finally:
        feeder.stop()
        beacons.close()


def test_silently_stalled_scan_is_an_error_within_the_stall_timeout_then_restarted(
        tmp_path, ros_env, probe, processes, bus) -> None:
    port = free_udp_port()
    processes.append(start_fake(bus, port, ros_env, tmp_path))
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    sightings = probe.subscribe(contract.TOPIC_SIGHTINGS, DiagnosticArray)
    processes.append(_scanner(ros_env, bus, tmp_path, **{'scanner.scanning_mode': 'passive'}))
    beacons = Beacons(port)
    feeder = _Feeder(beacons, minors=(5,))
    try:
        wait_until(lambda: _sightings(sightings, 5), 20.0, 'sightings in passive mode')
        beacons.send_raw({'control': 'stall', 'value': True})
        n_diag = len(diags)
        st = wait_until(lambda: _node_status(diags[n_diag:], lambda s: status_level(s) == ERROR),
                        10.0, 'ERROR for the stalled scan')
        assert 'stall' in st.message
        beacons.send_raw({'control': 'stall', 'value': False})
        n_diag = len(diags)
        wait_until(lambda: _node_status(diags[n_diag:], lambda s: status_level(s) == OK),
                   10.0, 'OK once advertisements flow again')
    finally:
        feeder.stop()
        beacons.close()


def test_no_adapter_is_an_error_and_the_node_keeps_running(
        tmp_path, ros_env, probe, processes, bus) -> None:
    processes.append(start_fake(bus, free_udp_port(), ros_env, tmp_path, '--no-adapter'))
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    scanner = _scanner(ros_env, bus, tmp_path)
    processes.append(scanner)
    st = wait_until(lambda: _node_status(diags, lambda s: status_level(s) == ERROR), 15.0,
                    'ERROR without an adapter')
    assert values_dict(st)['state'] == 'no_adapter'
    assert scanner.alive()
