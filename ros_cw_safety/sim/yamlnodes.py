"""
Line-aware YAML reading for scenario files (pure: PyYAML's composer, no I/O).

:func:`compose` turns YAML text into a tree of :class:`YNode` that keeps each value's line, so a
schema check can refuse a bad file with one message naming the key path and the line::

    fixed_site.yaml:14: workers[1].path[2].speed_mps: must be in 0..1.5 m/s, got -0.5
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterator

import yaml
from ros_cw_safety.errors import CwSafetyError


class ScenarioError(CwSafetyError, ValueError):
    """A scenario file that cannot be simulated; the message names file, line and key."""


@dataclass
class YNode:
    """One YAML value with its 1-based line: a scalar, a list of YNode or a dict of YNode."""

    value: Any
    line: int
    source: str
    path: str
    key_lines: dict[str, int] | None = None  # line of each key of a mapping

    def fail(self, message: str, key: str | None = None) -> ScenarioError:
        """A ScenarioError at this node (or at its ``key``'s line)."""
        line = self.line
        path = self.path
        if key is not None:
            line = (self.key_lines or {}).get(key, line)
            path = f'{path}.{key}' if path else key
        return ScenarioError(f'{self.source}:{line}: {path or "<top>"}: {message}')


def _convert(node: yaml.Node, source: str, path: str) -> YNode:
    line = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        items: dict[str, YNode] = {}
        key_lines: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = yaml.safe_load(yaml.serialize(key_node)) if key_node.tag != (
                'tag:yaml.org,2002:str') else key_node.value
            key = str(key)
            kline = key_node.start_mark.line + 1
            if key in items:
                raise ScenarioError(f'{source}:{kline}: {path + "." if path else ""}{key}: '
                                    'duplicate key')
            child = f'{path}.{key}' if path else key
            items[key] = _convert(value_node, source, child)
            key_lines[key] = kline
        return YNode(items, line, source, path, key_lines)
    if isinstance(node, yaml.SequenceNode):
        return YNode([_convert(v, source, f'{path}[{i}]') for i, v in enumerate(node.value)],
                     line, source, path)
    # Scalars: let the safe resolver type them (int, float, bool, null, str).
    value = yaml.safe_load(yaml.serialize(node))
    return YNode(value, line, source, path)


def compose(text: str, source: str) -> YNode:
    """Parse YAML text into a YNode tree; a syntax error becomes a ScenarioError with its line."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark
        line = mark.line + 1 if mark is not None else 0
        raise ScenarioError(f'{source}:{line}: YAML syntax error: {err.problem}') from err
    if root is None:
        raise ScenarioError(f'{source}:1: <top>: empty scenario file')
    return _convert(root, source, '')


class Fields:
    """
    Schema reader over one YAML mapping: take keys by type, then refuse what was not taken.

    ``f = Fields(node); x = f.number('x_m'); ...; f.done()`` — ``done`` names the first unknown
    key and its line.
    """

    def __init__(self, node: YNode) -> None:
        if not isinstance(node.value, dict):
            raise node.fail(f'expected a mapping, got {_kind(node.value)}')
        self.node = node
        self.items: dict[str, YNode] = node.value
        self.taken: set[str] = set()

    def has(self, key: str) -> bool:
        """True when the mapping holds ``key``."""
        return key in self.items

    def raw(self, key: str, required: bool = True) -> YNode | None:
        """The YNode under ``key`` (marks it known); a missing required key fails."""
        self.taken.add(key)
        if key not in self.items:
            if required:
                raise self.node.fail(f'missing required field "{key}"')
            return None
        return self.items[key]

    def number(self, key: str, default: float | None = None, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, unit: str = '') -> float:
        """A finite number in [lo, hi] (or (lo, hi] with ``lo_open``)."""
        node = self.raw(key, required=default is None)
        if node is None:
            return float(default)  # type: ignore[arg-type]
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or abs(v) == float(
                'inf'):
            raise node.fail(f'expected a finite number, got {v!r}')
        v = float(v)
        bad = (lo is not None and (v < lo or (lo_open and v == lo))) or (hi is not None and v > hi)
        if bad:
            rng = f'{"(" if lo_open else "["}{lo if lo is not None else "-inf"}, '
            rng += f'{hi if hi is not None else "inf"}]'
            raise node.fail(f'must be in {rng}{" " + unit if unit else ""}, got {v!r}')
        return v

    def integer(self, key: str, default: int | None = None, *, lo: int | None = None,
                hi: int | None = None) -> int:
        """An integer in [lo, hi]."""
        node = self.raw(key, required=default is None)
        if node is None:
            return int(default)  # type: ignore[arg-type]
        v = node.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise node.fail(f'expected an integer, got {v!r}')
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise node.fail(f'must be in [{lo}, {hi}], got {v!r}')
        return v

    def boolean(self, key: str, default: bool | None = None) -> bool:
        """True or false."""
        node = self.raw(key, required=default is None)
        if node is None:
            return bool(default)
        if not isinstance(node.value, bool):
            raise node.fail(f'expected true or false, got {node.value!r}')
        return node.value

    def string(self, key: str, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str:
        """A string, optionally one of ``choices``."""
        node = self.raw(key, required=default is None)
        if node is None:
            return str(default)
        v = node.value
        if not isinstance(v, str):
            raise node.fail(f'expected a string, got {v!r}')
        if choices is not None and v not in choices:
            raise node.fail(f'must be one of {", ".join(choices)}, got {v!r}')
        return v

    def sequence(self, key: str, required: bool = False) -> list[YNode]:
        """A list (empty when absent and not required)."""
        node = self.raw(key, required=required)
        if node is None:
            return []
        if not isinstance(node.value, list):
            raise node.fail(f'expected a list, got {_kind(node.value)}')
        return node.value

    def mapping(self, key: str, required: bool = False) -> YNode | None:
        """A nested mapping node (None when absent and not required)."""
        node = self.raw(key, required=required)
        if node is not None and not isinstance(node.value, dict):
            raise node.fail(f'expected a mapping, got {_kind(node.value)}')
        return node

    def pair(self, key: str, default: tuple[float, float] | None = None) -> tuple[float, float]:
        """A [x, y] pair of numbers."""
        node = self.raw(key, required=default is None)
        if node is None:
            return default  # type: ignore[return-value]
        v = node.value
        ok = isinstance(v, list) and len(v) == 2 and all(
            isinstance(e.value, (int, float)) and not isinstance(e.value, bool) for e in v)
        if not ok:
            raise node.fail('expected [x, y] (two numbers)')
        return float(v[0].value), float(v[1].value)

    def done(self) -> None:
        """Refuse the first key that no reader asked for."""
        for key in self.items:
            if key not in self.taken:
                known = ', '.join(sorted(self.taken))
                raise self.node.fail(f'unknown key (known here: {known})', key=key)

    def __iter__(self) -> Iterator[str]:
        return iter(self.items)


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return 'a mapping'
    if isinstance(value, list):
        return 'a list'
    return repr(value)
