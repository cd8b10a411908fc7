"""Test helper: headless Chromium (Debian's chromium) driven over the DevTools protocol."""

from __future__ import annotations

import base64
import itertools
import json
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import Any

import websocket  # websocket-client

CHROMIUM_FLAGS = [
    '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--autoplay-policy=no-user-gesture-required', '--remote-allow-origins=*',
    '--window-size=1280,800', '--remote-debugging-port=0',
]


def chromium_binary() -> str:
    """The Debian chromium executable (the test fails clearly when it is missing)."""
    for name in ('chromium', 'chromium-browser'):
        path = shutil.which(name)
        if path:
            return path
    raise AssertionError('chromium is not installed (apt-get install -y chromium)')


class Browser:
    """One headless Chromium with a fresh profile, one page, CDP over a websocket."""

    def __init__(self, url: str, profile: Path, log: Path) -> None:
        profile.mkdir(parents=True, exist_ok=True)
        self._log = open(log, 'w')  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            [chromium_binary(), *CHROMIUM_FLAGS, f'--user-data-dir={profile}', url],
            stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)
        port_file = profile / 'DevToolsActivePort'
        deadline = time.monotonic() + 30.0
        while not (port_file.is_file() and port_file.read_text().strip()):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                raise AssertionError(f'chromium did not start: {log.read_text()[-2000:]}')
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        ws_url = None
        while ws_url is None:
            with urllib.request.urlopen(f'http://127.0.0.1:{port}/json/list', timeout=5) as r:
                pages = [t for t in json.load(r) if t.get('type') == 'page']
            if pages:
                ws_url = pages[0]['webSocketDebuggerUrl']
            elif time.monotonic() > deadline:
                raise AssertionError('chromium has no page target')
            else:
                time.sleep(0.1)
        self.ws = websocket.create_connection(ws_url, timeout=10, suppress_origin=True)
        self._ids = itertools.count(1)

    def call(self, method: str, **params: Any) -> dict:
        """One CDP command; returns its result (events in between are skipped)."""
        msg_id = next(self._ids)
        self.ws.send(json.dumps({'id': msg_id, 'method': method, 'params': params}))
        while True:
            reply = json.loads(self.ws.recv())
            if reply.get('id') == msg_id:
                if 'error' in reply:
                    raise AssertionError(f'{method}: {reply["error"]}')
                return reply.get('result', {})

    def eval(self, expression: str) -> Any:
        """Value of a JavaScript expression in the page."""
        res = self.call('Runtime.evaluate', expression=expression, returnByValue=True)
        if 'exceptionDetails' in res:
            raise AssertionError(f'{expression}: {res["exceptionDetails"]}')
        return res['result'].get('value')

    def screenshot(self, path: Path) -> Path:
        """PNG of the page."""
        data = self.call('Page.captureScreenshot', format='png')['data']
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        """Close the page and the browser."""
        try:
            self.ws.close()
        finally:
            if self.proc.poll() is None:
                self.proc.terminate()
                try:
                    self.proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
            self._log.close()
