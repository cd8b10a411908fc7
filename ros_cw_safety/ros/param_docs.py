"""
The parameters of every node, read from their config dataclasses (docs/parameters.md).

Each node declares its parameters with ``declare_config(self, SomeConfig)``; this module finds
that class in the node's module and walks its fields (metadata: description, bounds, choices),
so the reference document and the bring-up file checks come from the code itself.

    python -m ros_cw_safety.ros.param_docs > docs/parameters.md
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import math
import sys
import typing
from typing import Any, Iterator

NODES = ('vlp16_driver', 'extraction', 'odometry', 'tracker', 'ble_scanner',
         'identity_fusion', 'geofence', 'display')


def node_config_class(node: str) -> type:
    """The config dataclass a node passes to declare_config."""
    module = importlib.import_module(f'ros_cw_safety.nodes.{node}')
    tree = ast.parse(inspect.getsource(module))
    for call in ast.walk(tree):
        if (isinstance(call, ast.Call) and getattr(call.func, 'id', None) == 'declare_config'
                and len(call.args) >= 2 and isinstance(call.args[1], ast.Name)):
            return getattr(module, call.args[1].id)
    raise LookupError(f'{node}: no declare_config(self, Config) call found')


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def walk_parameters(cls: type, prefix: str = '') -> Iterator[tuple[str, Any, Any, dict]]:
    """(name, type hint, default, metadata) of every parameter of a config class."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            yield from walk_parameters(hint, f'{prefix}{f.name}.')
        else:
            yield f'{prefix}{f.name}', hint, _default(f), dict(f.metadata)


def parameter_names(node: str) -> set[str]:
    """Every parameter name a node declares."""
    return {name for name, *_ in walk_parameters(node_config_class(node))}


def _type_name(hint: Any) -> str:
    origin = typing.get_origin(hint)
    if origin in (list, tuple):
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        return f'{args[0].__name__}[]' if args else 'list'
    return getattr(hint, '__name__', str(hint))


def _fmt_default(value: Any) -> str:
    if isinstance(value, float) and math.isnan(value):
        return 'nan'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_fmt_default(v) for v in value) + ']'
    if isinstance(value, str):
        return f"'{value}'"
    return str(value)


def _fmt_range(md: dict) -> str:
    if md.get('choices'):
        return ' \\| '.join(md['choices'])
    lo, hi = md.get('min'), md.get('max')
    if lo is None and hi is None:
        return ''
    return f'{"" if lo is None else lo} … {"" if hi is None else hi}'


def render() -> str:
    """docs/parameters.md."""
    out = [
        '# Node parameters',
        '',
        'Generated from the nodes\' config dataclasses by '
        '`python -m ros_cw_safety.ros.param_docs > docs/parameters.md` (a test keeps it '
        'current). Dotted names are sections; every parameter is typed and validated at '
        'start: a bad value is one error line and exit code 2.',
        '',
    ]
    for node in NODES:
        cls = node_config_class(node)
        out += [f'## {node}', '', f'Config class: `{cls.__module__}.{cls.__name__}`.', '',
                '| parameter | type | default | range / choices | description |',
                '|---|---|---|---|---|']
        for name, hint, default, md in walk_parameters(cls):
            desc = str(md.get('description', '')).replace('|', '\\|').replace('\n', ' ')
            out.append(f'| `{name}` | {_type_name(hint)} | {_fmt_default(default)} | '
                       f'{_fmt_range(md)} | {desc} |')
        out.append('')
    return '\n'.join(out)


if __name__ == '__main__':
    sys.stdout.write(render())
