"""Shared fixtures: a private ROS domain, its environment, probes and node processes."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator

import pytest
from ros_harness import REPO, NodeProcess, RosProbe, allocate_domain

SHARED_DATA = REPO.parent / 'shared' / 'data'


@pytest.fixture
def shared_data() -> Path:
    """The real VLP-16 recordings (../shared/data); never copied into the project."""
    if not SHARED_DATA.is_dir():
        pytest.fail(f'real recordings missing: {SHARED_DATA} (see ../shared/data/README.md)')
    return SHARED_DATA


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[int]:
    """A ROS_DOMAIN_ID held by this test alone; the test process joins it too."""
    from ros_cw_safety.rosenv import ros_environment

    dom, lock = allocate_domain()
    env = ros_environment(dom, 'localhost')
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION',
                'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        monkeypatch.setenv(key, env[key])
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    try:
        yield dom
    finally:
        lock.close()


@pytest.fixture
def ros_env(ros_domain: int) -> dict[str, str]:
    """Environment for node processes in the test's domain (source tree first on the path)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(REPO), env.get('PYTHONPATH')]))
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture
def probe(ros_domain: int) -> Iterator[RosProbe]:
    """The test's own rclpy participant in the private domain."""
    p = RosProbe(ros_domain)
    try:
        yield p
    finally:
        p.close()


@pytest.fixture
def processes() -> Iterator[list[NodeProcess]]:
    """Append started NodeProcess objects here; all are stopped at teardown."""
    procs: list[NodeProcess] = []
    try:
        yield procs
    finally:
        for proc in reversed(procs):
            proc.stop()
