"""The operator display in headless Chromium against a running geofence over DDS."""

from __future__ import annotations

import os
import re
import shutil
import sys
import time
from pathlib import Path

import pytest
import yaml
from ros_harness import NodeProcess, wait_until

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'zones'))
from cdp_browser import Browser  # noqa: E402
from geofence_feed import Feed  # noqa: E402
from ros_cw_safety import contract as c  # noqa: E402

ZONES = {'version': 1, 'derived': {'motion_area': True, 'pit': False}, 'zones': [{
    'name': 'spoil_heap', 'category': 'outdoor', 'alert_level': 'CAUTION',
    'polygon': [[8.0, 6.0], [12.0, 6.0], [12.0, 10.0], [8.0, 10.0], [8.0, 6.0]]}]}
MACHINE = {'machine.sensor_offset_x_m': 0.0, 'machine.sensor_offset_y_m': 0.0,
           'machine.max_reach_m': 5.0}


def _display_url(proc: NodeProcess) -> str | None:
    m = re.search(r'operator display at (http://\S+)', proc.output())
    return m.group(1) if m else None


@pytest.fixture
def graph(tmp_path, ros_env, probe, processes):
    zfile = tmp_path / 'zones.yaml'
    zfile.write_text(yaml.safe_dump(ZONES))
    geofence = NodeProcess.node('geofence', ros_env, tmp_path, parameters={
        'zones_file': str(zfile), 'transgression_log': '', **MACHINE})
    display = NodeProcess.node('display', ros_env, tmp_path, parameters={
        'port': 0, 'watchdog_s': 1.0, **MACHINE})
    processes += [geofence, display]
    url = wait_until(lambda: _display_url(display), 20.0, 'the display URL')
    feed = Feed(probe)
    feed.workers[1] = (14.0, 0.0)
    feed.workers[2] = (10.0, 8.0)
    feed.names[2] = 'Suzuki'
    feed.send['identified'] = True
    probe.wait_for_subscribers(feed.pubs['tracks'], n=2, timeout_s=20.0)
    feed.start()
    browser = Browser(url, tmp_path / 'chromium-profile', tmp_path / 'chromium.log')
    try:
        yield geofence, feed, browser
    finally:
        browser.close()
        feed.stop()


def _banner(browser) -> tuple[str, str, str]:
    # The page may still be loading: no banner yet reads as (None, None, None).
    return tuple(browser.eval(
        "(b => b ? [b.dataset.level, b.dataset.source,"
        " document.getElementById('banner-detail').textContent] : [null, null, null])"
        "(document.getElementById('banner'))"))


def test_banner_goes_clear_to_danger_with_sound_and_fault_when_alerts_stop(
        graph, tmp_path) -> None:
    geofence, feed, browser = graph
    # Worker 2 stands on the spoil heap (CAUTION), far from the machine.
    wait_until(lambda: _banner(browser)[0] == 'CAUTION', 20.0, 'the CAUTION banner')
    assert 'Suzuki (spoil heap)' in _banner(browser)[2]
    feed.move(2, 14.0, 8.0)
    wait_until(lambda: _banner(browser)[0] == 'CLEAR', 10.0, 'the CLEAR banner')
    assert _banner(browser)[1] == 'alerts'
    assert browser.eval("getComputedStyle(document.getElementById('banner'))"
                        ".backgroundColor") == 'rgb(27, 127, 58)'
    beeps = browser.eval('window.cw.beeps')
    # A worker steps next to the bucket: DANGER banner, row, sound.
    t0 = time.monotonic()
    feed.move(1, 4.0, 1.0)
    wait_until(lambda: _banner(browser)[0] == 'DANGER', 5.0, 'the DANGER banner')
    page_latency = time.monotonic() - t0
    assert page_latency < 1.0
    assert 'track 1' in _banner(browser)[2]
    rows = browser.eval("[...document.querySelectorAll('#agents tbody tr')]"
                        ".map(r => [r.dataset.trackId, r.dataset.level, r.cells[0].textContent])")
    assert ['1', 'DANGER', 'track 1'] in rows and ['2', 'CLEAR', 'Suzuki'] in rows
    wait_until(lambda: browser.eval('window.cw.beeps') > beeps, 3.0, 'a DANGER beep')
    assert browser.eval("window.cw.state.zones.map(z => z.name).sort().join(',')") == \
        'motion_area,spoil_heap'
    assert browser.eval('window.cw.state.machine !== null && window.cw.state.bucket !== null')
    shot = browser.screenshot(tmp_path / 'display_danger.png')
    assert shot.stat().st_size > 10_000
    artefacts = os.environ.get('CW_SAFETY_ARTEFACT_DIR')
    if artefacts:
        Path(artefacts).mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, Path(artefacts) / shot.name)
    # The geofence dies: alert messages stop, the page's watchdog shows FAULT.
    geofence.stop()
    t_stop = time.monotonic()
    wait_until(lambda: _banner(browser)[0] == 'FAULT', 5.0, 'the watchdog FAULT')
    level, source, detail = _banner(browser)
    assert source == 'watchdog' and 'no alert messages' in detail
    assert time.monotonic() - t_stop < 2.5
    browser.screenshot(tmp_path / 'display_fault.png')
    if artefacts:
        shutil.copy(tmp_path / 'display_fault.png', Path(artefacts) / 'display_fault.png')
    # It stays FAULT (never silently clear).
    time.sleep(1.0)
    assert _banner(browser)[0] == 'FAULT'
    assert c.ALERT_FAULT == 'FAULT'
