"""The package stays colcon-buildable and its manifest matches what the code uses."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from ros_harness import REPO

MESSAGE_PACKAGES = ('sensor_msgs', 'std_msgs', 'geometry_msgs', 'nav_msgs',
                    'visualization_msgs', 'diagnostic_msgs', 'rosgraph_msgs')


def _exec_depends() -> set[str]:
    root = ET.parse(REPO / 'package.xml').getroot()
    assert root.get('format') == '3'
    return {e.text for e in root.iter('exec_depend')}


def test_every_message_package_the_code_imports_is_an_exec_depend() -> None:
    used = set()
    for path in (REPO / 'ros_cw_safety').rglob('*.py'):
        for pkg in MESSAGE_PACKAGES:
            if re.search(rf'^\s*(from|import) {pkg}\b', path.read_text(), re.M):
                used.add(pkg)
    assert used, 'no message package used at all?'
    missing = used - _exec_depends()
    assert not missing, f'package.xml lacks exec_depend on {sorted(missing)}'


def test_colcon_build_installs_nodes_config_and_the_ament_marker(tmp_path) -> None:
    colcon = Path(sys.executable).with_name('colcon')
    assert colcon.exists(), 'colcon is a test dependency (requirements-test.txt)'
    src = tmp_path / 'src' / 'ros_cw_safety'
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', '__pycache__', '*.egg-info', 'eval_out'))
    out = subprocess.run([str(colcon), 'build', '--packages-select', 'ros_cw_safety'],
                         cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stdout + out.stderr
    inst = tmp_path / 'install' / 'ros_cw_safety'
    assert (inst / 'share/ament_index/resource_index/packages/ros_cw_safety').is_file()
    assert (inst / 'share/ros_cw_safety/package.xml').is_file()
    for cfg in ('fastdds.xml', 'site.yaml', 'workers.yaml'):
        assert (inst / 'share/ros_cw_safety/config' / cfg).is_file()
    setup_py = (REPO / 'setup.py').read_text()
    nodes = re.search(r'NODES = \[(.*?)\]', setup_py, re.S).group(1)
    for node in re.findall(r"'(\w+)'", nodes):
        assert (inst / 'lib/ros_cw_safety' / node).is_file(), f'no ros2 run entry for {node}'
    assert (inst / 'lib/ros_cw_safety/cw-safety').is_file()


def test_every_node_console_script_has_its_node_module_with_a_main() -> None:
    setup_py = (REPO / 'setup.py').read_text()
    nodes = re.findall(r"'(\w+)'", re.search(r'NODES = \[(.*?)\]', setup_py, re.S).group(1))
    assert len(nodes) == 8
    for node in nodes:
        text = (REPO / 'ros_cw_safety/nodes' / f'{node}.py').read_text()
        assert re.search(r'^main = main_for\(', text, re.M) or 'def main(' in text, node
        assert "if __name__ == '__main__':" in text, f'{node}: not runnable with python -m'
