"""
Test harness: real node processes over DDS in a private ROS_DOMAIN_ID, waited on by condition.

- :func:`allocate_domain` picks a domain no other test process on this machine holds (flock),
  so suites can run in parallel;
- :class:`NodeProcess` runs one node (``python -m ros_cw_safety.nodes.<name>``) or any command
  as a real process with its output in a log file, and always tears it down;
- :class:`RosProbe` is the test's own rclpy participant (private Context) that subscribes,
  publishes and waits for conditions with a deadline (discovery takes ~2 s in 10-40 % of starts,
  so every wait is >= 5 s and never a bare sleep).
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import yaml

REPO = Path(__file__).resolve().parent.parent
DOMAIN_RANGE = range(100, 200)
_LOCK_DIR = Path('/tmp/cw_safety_test_domains')


def allocate_domain() -> tuple[int, Any]:
    """Return a free ROS domain id and the open lock file that holds it (keep it open)."""
    _LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAIN_RANGE)
    for i in range(len(DOMAIN_RANGE)):
        dom = DOMAIN_RANGE[(start + i) % len(DOMAIN_RANGE)]
        fh = open(_LOCK_DIR / f'{dom}.lock', 'w')  # noqa: SIM115 - held for the test's life
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return dom, fh
        except BlockingIOError:
            fh.close()
    raise RuntimeError('no free ROS domain id for the test')


def wait_until(predicate: Callable[[], Any], timeout_s: float, what: str,
               poll_s: float = 0.02) -> Any:
    """Poll ``predicate`` until truthy; raise AssertionError naming ``what`` on timeout."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout_s:.1f} s waiting for {what}')
        time.sleep(poll_s)


class NodeProcess:
    """One real process of the graph under test."""

    def __init__(
        self,
        argv: list[str],
        env: dict[str, str],
        log_path: Path,
        name: str = 'node',
    ) -> None:
        self.name = name
        self.argv = argv
        self.log_path = log_path
        self._log = open(log_path, 'w')  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            argv, env=env, stdin=subprocess.DEVNULL, stdout=self._log,
            stderr=subprocess.STDOUT, start_new_session=True, cwd=str(REPO),
        )

    @classmethod
    def node(
        cls,
        executable: str,
        env: dict[str, str],
        tmp_path: Path,
        *,
        name: str | None = None,
        parameters: dict[str, Any] | None = None,
        remaps: dict[str, str] | None = None,
        extra_args: Iterable[str] = (),
    ) -> NodeProcess:
        """Start ``ros_cw_safety.nodes.<executable>`` with parameters and remaps."""
        name = name or executable
        argv = [sys.executable, '-m', f'ros_cw_safety.nodes.{executable}', *extra_args,
                '--ros-args', '-r', f'__node:={name}']
        if parameters:
            pfile = tmp_path / f'{name}_params.yaml'
            pfile.write_text(yaml.safe_dump({'/**': {'ros__parameters': parameters}}))
            argv += ['--params-file', str(pfile)]
        for src, dst in (remaps or {}).items():
            argv += ['-r', f'{src}:={dst}']
        return cls(argv, env, tmp_path / f'{name}.log', name=name)

    def output(self) -> str:
        """Everything the process printed so far."""
        self._log.flush()
        return self.log_path.read_text(errors='replace')

    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    def wait_exit(self, timeout_s: float) -> int:
        """Wait for the process to exit by itself and return its code."""
        return self.proc.wait(timeout=timeout_s)

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGINT the process group, then SIGKILL after ``timeout_s``."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


class RosProbe:
    """The test's own rclpy participant, spinning in a background thread."""

    def __init__(self, domain_id: int, name: str = 'test_probe') -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self._lock = threading.Lock()
        self.messages: dict[str, list[Any]] = {}
        self.receive_times: dict[str, list[float]] = {}
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception:  # noqa: BLE001 - shutdown race
            pass

    def subscribe(self, topic: str, msg_type: Any, qos: Any = None, raw: bool = False) -> list:
        """Collect every message on ``topic``; returns the (live) list."""
        from ros_cw_safety.ros.qos import RELIABLE_QOS

        with self._lock:
            store = self.messages.setdefault(topic, [])
            times = self.receive_times.setdefault(topic, [])

        def cb(msg: Any) -> None:
            with self._lock:
                store.append(msg)
                times.append(time.monotonic())

        self.node.create_subscription(msg_type, topic, cb, qos or RELIABLE_QOS, raw=raw)
        return store

    def publisher(self, topic: str, msg_type: Any, qos: Any = None) -> Any:
        """A publisher on ``topic``."""
        from ros_cw_safety.ros.qos import RELIABLE_QOS

        return self.node.create_publisher(msg_type, topic, qos or RELIABLE_QOS)

    def wait_for(self, predicate: Callable[[], Any], timeout_s: float = 10.0,
                 what: str = 'condition') -> Any:
        """Wait for ``predicate`` with a deadline."""
        return wait_until(predicate, timeout_s, what)

    def wait_for_messages(self, topic: str, n: int = 1, timeout_s: float = 10.0) -> list:
        """Wait until ``n`` messages arrived on ``topic``; returns a snapshot."""
        self.wait_for(lambda: len(self.messages.get(topic, [])) >= n, timeout_s,
                      f'{n} message(s) on {topic}')
        with self._lock:
            return list(self.messages[topic])

    def wait_for_subscribers(self, pub: Any, n: int = 1, timeout_s: float = 10.0) -> None:
        """
        Wait until ``pub`` has matched ``n`` subscriptions, then for them to match it back.

        Our side of a match is all a publisher can observe; a best-effort sample sent before
        the subscriber has matched us is lost on its side (a node's first revolution never
        arrived, CI). Both sides complete within milliseconds of each other, hence the short
        settle (the replay's MATCH_SETTLE_S).
        """
        from ros_cw_safety.bag.replay_command import MATCH_SETTLE_S

        self.wait_for(lambda: pub.get_subscription_count() >= n, timeout_s,
                      f'{n} subscriber(s) on {pub.topic_name}')
        time.sleep(MATCH_SETTLE_S)

    def close(self) -> None:
        """Shut the participant down."""
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2.0)
