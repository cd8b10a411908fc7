"""docs/parameters.md and the shipped bring-up files match the nodes' declared parameters."""

from __future__ import annotations

import pytest
from ros_cw_safety.bringup.config import load_bringup
from ros_cw_safety.ros.param_docs import NODES, parameter_names, render
from ros_harness import REPO

BRINGUP_FILES = sorted((REPO / 'config').glob('*.yaml'))


def test_parameter_reference_is_generated_from_the_code() -> None:
    current = (REPO / 'docs' / 'parameters.md').read_text()
    assert current == render(), (
        'docs/parameters.md is out of date: python -m ros_cw_safety.ros.param_docs > '
        'docs/parameters.md')


def test_every_node_declares_its_parameters_through_a_config_class() -> None:
    for node in NODES:
        assert parameter_names(node), node


def _bringup_files() -> list:
    out = []
    for path in BRINGUP_FILES:
        text = path.read_text()
        if text.lstrip().startswith(('bringup:', '#')) and '\nnodes:' in text:
            out.append(path)
    return out


def test_the_shipped_bringup_files_are_found() -> None:
    names = {p.name for p in _bringup_files()}
    assert 'site.yaml' in names


@pytest.mark.parametrize('path', _bringup_files(), ids=lambda p: p.name)
def test_shipped_bringup_files_set_only_parameters_their_nodes_declare(path) -> None:
    cfg = load_bringup(path)
    for spec in cfg.nodes:
        if not spec.is_ros_node or not spec.executable.startswith('ros_cw_safety.nodes.'):
            continue
        node = spec.executable.rsplit('.', 1)[1]
        known = parameter_names(node) | {'use_sim_time'}

        def flat(d: dict, prefix: str = '') -> list[str]:
            keys = []
            for k, v in d.items():
                if isinstance(v, dict):
                    keys += flat(v, f'{prefix}{k}.')
                else:
                    keys.append(f'{prefix}{k}')
            return keys

        unknown = sorted(set(flat(spec.parameters)) - known)
        assert not unknown, f'{path.name}: nodes.{spec.name}: unknown parameters {unknown}'
