"""The bring-up supervises real node processes: restart with report, clean stop, no orphans."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from ros_cw_safety.ros.diagnostics import values_dict
from ros_harness import REPO, wait_until
from std_msgs.msg import String


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); it is gone for our purposes once reaped or defunct.
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().split()[2] != 'Z'
    except FileNotFoundError:
        return False


def _start_bringup(tmp_path, ros_env, ros_domain, nodes) -> tuple[subprocess.Popen, object]:
    cfg = tmp_path / 'graph.yaml'
    cfg.write_text(yaml.safe_dump({
        'bringup': {'domain_id': ros_domain, 'backoff_initial_s': 0.2},
        'nodes': nodes,
    }))
    env = dict(ros_env)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO / 'test' / 'nodes'), env['PYTHONPATH']])
    log = open(tmp_path / 'bringup.log', 'w')  # noqa: SIM115
    proc = subprocess.Popen(
        [sys.executable, '-m', 'ros_cw_safety.cli', 'bringup', '--config', str(cfg)],
        env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    return proc, log


def test_killed_node_is_restarted_reported_and_sigint_leaves_no_process(
        tmp_path, ros_env, ros_domain, probe) -> None:
    ticks = probe.subscribe('tick', String)
    diags = probe.subscribe('/diagnostics', DiagnosticArray)
    proc, log = _start_bringup(tmp_path, ros_env, ros_domain, {
        'ticker_a': {'module': 'ticker_node', 'ros__parameters': {'rate_hz': 20.0}},
        'ticker_b': {'module': 'ticker_node', 'ros__parameters': {'rate_hz': 20.0}},
    })
    try:
        def pids() -> set[int]:
            return {int(m.data.split(':')[0]) for m in list(ticks)}

        first = wait_until(lambda: pids() if len(pids()) == 2 else None, 15.0, 'two tickers')
        victim = min(first)
        os.kill(victim, signal.SIGKILL)
        wait_until(lambda: len(pids() - first) >= 1, 15.0, 'a restarted ticker publishing')

        def restart_reported() -> bool:
            for arr in list(diags):
                for st in arr.status:
                    if st.name.startswith('bringup/ticker_') and \
                            int(values_dict(st).get('restarts', '0')) >= 1:
                        return True
            return False

        wait_until(restart_reported, 10.0, 'the restart on /diagnostics')
        all_pids = pids()
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        code = proc.wait(timeout=10.0)
        elapsed = time.monotonic() - t0
        assert code == 0
        assert elapsed < 5.0, f'stop took {elapsed:.1f} s'
        wait_until(lambda: not any(_pid_alive(p) for p in all_pids), 2.0, 'no node process left')
        text = (tmp_path / 'bringup.log').read_text()
        assert '[ticker_a]' in text and '[ticker_b]' in text, 'log lines not prefixed by node'
        assert 'restarted (restart #1)' in text
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()


def test_node_config_error_stops_the_graph_with_a_clear_message(
        tmp_path, ros_env, ros_domain) -> None:
    proc, log = _start_bringup(tmp_path, ros_env, ros_domain, {
        'ticker_bad': {'module': 'ticker_node', 'ros__parameters': {'rate_hz': 500.0}},
    })
    try:
        code = proc.wait(timeout=20.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        log.close()
    text = (tmp_path / 'bringup.log').read_text()
    assert code == 2
    assert 'invalid configuration' in text and 'rate_hz' in text
    assert 'Traceback' not in text
