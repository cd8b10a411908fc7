"""The algorithm core never imports rclpy: pure core, thin nodes (STYLE.md)."""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys

import ros_cw_safety

# Subpackages/modules that are ROS glue by design; everything else must stay pure.
ROS_SIDE = (
    'ros_cw_safety.ros',
    'ros_cw_safety.nodes',
    'ros_cw_safety.cli',
    'ros_cw_safety.bringup.command',
    'ros_cw_safety.bag.replay',
    'ros_cw_safety.bag.record',
    'ros_cw_safety.bag.replay_command',
    'ros_cw_safety.bag.record_command',
    'ros_cw_safety.evaluation.runner',
    'ros_cw_safety.evaluation.recorder',
    'ros_cw_safety.evaluation.command',
    'ros_cw_safety.sim.demo',
    'ros_cw_safety.sim.command',
    'ros_cw_safety.sim.ros_output',
)

_PROBE = r'''
import importlib, json, sys
mods = json.loads(sys.argv[1])
bad = {}
for m in mods:
    before = 'rclpy' in sys.modules
    importlib.import_module(m)
    if not before and 'rclpy' in sys.modules:
        bad[m] = True
        # unload so the next module is judged on its own imports
        for k in [k for k in sys.modules if k == 'rclpy' or k.startswith('rclpy.')]:
            del sys.modules[k]
print(json.dumps(sorted(bad)))
'''


def pure_modules() -> list[str]:
    mods = []
    for info in pkgutil.walk_packages(ros_cw_safety.__path__, 'ros_cw_safety.'):
        if any(info.name == r or info.name.startswith(r + '.') for r in ROS_SIDE):
            continue
        if info.name.startswith('ros_cw_safety.web'):
            continue
        mods.append(info.name)
    return mods


def test_walk_finds_the_core_modules() -> None:
    mods = pure_modules()
    for expected in ('ros_cw_safety.contract', 'ros_cw_safety.points', 'ros_cw_safety.config',
                     'ros_cw_safety.bringup.supervisor', 'ros_cw_safety.velodyne.vlp16'):
        assert expected in mods


def test_no_core_module_imports_rclpy() -> None:
    mods = pure_modules()
    out = subprocess.run([sys.executable, '-c', _PROBE, json.dumps(mods)],
                         capture_output=True, text=True, check=True, timeout=120)
    offenders = json.loads(out.stdout.strip().splitlines()[-1])
    assert offenders == [], f'rclpy reached the pure core through: {offenders}'
