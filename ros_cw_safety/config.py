"""
Frozen config dataclasses with validated, unit-named fields.

Each component owns one ``@dataclass(frozen=True)`` whose fields carry units in their names
(``max_range_m``) and whose metadata holds a description and optional bounds::

    @dataclass(frozen=True)
    class DriverConfig:
        max_range_m: float = field(default=100.0, metadata=meta('Max range.', min=0.1))

        def __post_init__(self) -> None:
            validate(self)

:func:`validate` checks types and bounds and raises :class:`ConfigError` naming the field.
The ROS layer (``ros_cw_safety.ros.params``) declares one typed, described parameter per field
from the same metadata, so ROS parameters mirror the config schema.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any, Mapping

from ros_cw_safety.errors import ConfigError


def meta(
    description: str,
    *,
    min: float | None = None,  # noqa: A002 - mirrors ParameterDescriptor ranges
    max: float | None = None,  # noqa: A002
    choices: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """Field metadata: description and optional bounds or allowed string values."""
    return {'description': description, 'min': min, 'max': max, 'choices': choices}


def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def validate(cfg: Any, prefix: str = '') -> None:
    """Check every field of a config dataclass against its type and metadata bounds."""
    hints = _field_types(type(cfg))
    for f in dataclasses.fields(cfg):
        name = f'{prefix}{f.name}'
        value = getattr(cfg, f.name)
        expected = hints[f.name]
        md = f.metadata
        if expected is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f'{name}: expected a number, got {value!r}')
            if not math.isfinite(float(value)):
                raise ConfigError(f'{name}: must be finite, got {value!r}')
            object.__setattr__(cfg, f.name, float(value))
        elif expected is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f'{name}: expected an integer, got {value!r}')
        elif expected is bool:
            if not isinstance(value, bool):
                raise ConfigError(f'{name}: expected true or false, got {value!r}')
        elif expected is str:
            if not isinstance(value, str):
                raise ConfigError(f'{name}: expected a string, got {value!r}')
        lo, hi = md.get('min'), md.get('max')
        if lo is not None and value < lo:
            raise ConfigError(f'{name}: must be >= {lo}, got {value!r}')
        if hi is not None and value > hi:
            raise ConfigError(f'{name}: must be <= {hi}, got {value!r}')
        choices = md.get('choices')
        if choices is not None and value not in choices:
            raise ConfigError(f'{name}: must be one of {", ".join(choices)}, got {value!r}')


def from_mapping(cls: type, values: Mapping[str, Any], prefix: str = '') -> Any:
    """Build a config dataclass from a mapping, refusing unknown keys by name."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f'{prefix}{unknown[0]}: unknown key (known: {", ".join(sorted(known))})')
    try:
        return cls(**values)
    except TypeError as err:
        msg = f'{prefix.rstrip(".") or cls.__name__}: {err}'
        raise ConfigError(msg) from err


def as_dict(cfg: Any) -> dict[str, Any]:
    """Plain dict of a config dataclass (for logging the effective config)."""
    return dataclasses.asdict(cfg)
