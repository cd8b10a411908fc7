"""The display's state and web server without ROS spinning: assets, /state, SSE, CLI."""

from __future__ import annotations

import json
import re
import urllib.error
import urllib.request
from importlib import resources

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_cw_safety import contract as c
from ros_cw_safety.cli import build_parser
from ros_cw_safety.nodes.display import DisplayConfig, DisplayServer, DisplayState
from ros_cw_safety.ros.diagnostics import make_status


def _alerts(level: str, agents=()) -> DiagnosticArray:
    arr = DiagnosticArray()
    arr.status.append(make_status(c.OVERALL_STATUS_NAME, c.ALERT_DIAG_LEVEL[level], level, {
        'level': level, 'protection': 'ok', 'faults': '', 'n_agents': len(agents),
        'revolution_stamp_ns': 5}))
    for tid, lv, name in agents:
        arr.status.append(make_status(f'agent/{tid}', c.ALERT_DIAG_LEVEL[lv], lv, {
            'track_id': tid, 'worker_name': name, 'level': lv, 'zone': 'motion_area',
            'distance_to_bucket_m': float('inf'), 'x_m': 1.0, 'y_m': 2.0}))
    return arr


@pytest.fixture
def server():
    state = DisplayState(DisplayConfig(port=0, heartbeat_s=0.1))
    srv = DisplayServer(state, '127.0.0.1', 0)
    srv.start()
    try:
        yield state, f'http://127.0.0.1:{srv.port}'
    finally:
        srv.stop()


def _get(url: str) -> tuple[str, bytes]:
    with urllib.request.urlopen(url, timeout=5) as r:
        return r.headers['Content-Type'], r.read()


def test_page_assets_are_served_from_the_package_and_fetch_nothing_outside(server) -> None:
    _, base = server
    for path, ctype in (('/', 'text/html'), ('/app.js', 'text/javascript'),
                        ('/style.css', 'text/css')):
        got, body = _get(base + path)
        assert got.startswith(ctype) and body
    with pytest.raises(urllib.error.HTTPError, match='404'):
        _get(base + '/../setup.py')
    web = resources.files('ros_cw_safety').joinpath('web')
    for f in web.iterdir():
        text = f.read_text()
        assert not re.search(r'(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/', text, re.I), f.name


def test_state_reflects_alerts_and_stream_pushes_each_alert_message(server) -> None:
    state, base = server
    assert json.loads(_get(base + '/state')[1])['alerts'] is None
    state.set_alerts(_alerts('DANGER', [(3, 'DANGER', 'Ito')]))
    snap = json.loads(_get(base + '/state')[1])
    assert snap['alerts']['level'] == 'DANGER' and snap['alerts_seq'] == 1
    agent = snap['alerts']['agents'][0]
    assert agent['worker_name'] == 'Ito' and agent['distance_to_bucket_m'] is None  # inf
    with urllib.request.urlopen(base + '/events', timeout=5) as r:
        assert r.headers['Content-Type'] == 'text/event-stream'
        first = json.loads(r.readline()[len(b'data: '):])
        r.readline()
        state.set_alerts(_alerts('CLEAR'))
        seqs = [first['alerts_seq']]
        while seqs[-1] < 2:
            line = r.readline()
            if line.startswith(b'data: '):
                seqs.append(json.loads(line[6:])['alerts_seq'])
    assert seqs[0] == 1 and seqs[-1] == 2


def test_a_status_array_without_the_overall_status_is_not_taken_as_protection() -> None:
    state = DisplayState(DisplayConfig())
    arr = DiagnosticArray()
    arr.status.append(make_status('agent/1', 0, 'CLEAR', {'level': 'CLEAR'}))
    state.set_alerts(arr)
    assert state.snapshot()['alerts'] is None and state.snapshot()['alerts_seq'] == 0


def test_cli_offers_the_display_subcommand() -> None:
    from ros_cw_safety.cli import SUBCOMMANDS

    parser = build_parser({'display': SUBCOMMANDS['display']})
    args = parser.parse_args(['display', '--port', '0', '--bind', '0.0.0.0'])
    assert (args.port, args.bind, args.watchdog) == (0, '0.0.0.0', 1.0)
    assert callable(args._run)
