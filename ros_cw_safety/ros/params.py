"""
Declare ROS parameters from a config dataclass and build the frozen config from them.

One typed, described parameter per dataclass field; nested dataclass fields become dotted
sections (``ground.max_slope_deg``). Out-of-range or mistyped values become a
:class:`~ros_cw_safety.errors.ConfigError` naming the parameter, which ``run_node`` turns into
one clear error line and a non-zero exit.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node
from ros_cw_safety.errors import ConfigError

_SCALARS = {
    float: ParameterType.PARAMETER_DOUBLE,
    int: ParameterType.PARAMETER_INTEGER,
    bool: ParameterType.PARAMETER_BOOL,
    str: ParameterType.PARAMETER_STRING,
}
_ARRAYS = {
    float: ParameterType.PARAMETER_DOUBLE_ARRAY,
    int: ParameterType.PARAMETER_INTEGER_ARRAY,
    bool: ParameterType.PARAMETER_BOOL_ARRAY,
    str: ParameterType.PARAMETER_STRING_ARRAY,
}


def _param_type(hint: Any) -> int:
    if hint in _SCALARS:
        return _SCALARS[hint]
    origin = typing.get_origin(hint)
    if origin in (list, tuple):
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        if args and args[0] in _ARRAYS:
            return _ARRAYS[args[0]]
    raise TypeError(f'no ROS parameter type for {hint!r}')


def _descriptor(name: str, hint: Any, md: typing.Mapping[str, Any]) -> ParameterDescriptor:
    desc = ParameterDescriptor(name=name, type=_param_type(hint))
    text = md.get('description', '')
    if md.get('choices'):
        text += f' One of: {", ".join(md["choices"])}.'
    desc.description = text
    lo, hi = md.get('min'), md.get('max')
    if hint is float and (lo is not None or hi is not None):
        desc.floating_point_range = [
            FloatingPointRange(
                from_value=float(lo if lo is not None else -1e300),
                to_value=float(hi if hi is not None else 1e300),
                step=0.0,
            )
        ]
    elif hint is int and (lo is not None or hi is not None):
        desc.integer_range = [
            IntegerRange(
                from_value=int(lo if lo is not None else -(2**62)),
                to_value=int(hi if hi is not None else 2**62),
                step=1,
            )
        ]
    return desc


def declare_config(node: Node, cls: type, prefix: str = '') -> Any:
    """
    Declare one parameter per field of ``cls`` (recursively) and return the built config.

    Raises ConfigError for a mistyped, out-of-range or otherwise invalid value.
    """
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        name = f'{prefix}{f.name}'
        if dataclasses.is_dataclass(hint):
            values[f.name] = declare_config(node, hint, prefix=f'{name}.')
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = None
        if isinstance(default, tuple):
            default = list(default)
        descriptor = _descriptor(name, hint, f.metadata)
        try:
            if default is None:
                node.declare_parameter(name, descriptor.type, descriptor)
            else:
                node.declare_parameter(name, default, descriptor)
        except InvalidParameterTypeException as err:
            raise ConfigError(f'{name}: wrong type ({err})') from err
        except InvalidParameterValueException as err:
            raise ConfigError(f'{name}: invalid value ({err})') from err
        except ParameterException as err:
            raise ConfigError(f'{name}: {err}') from err
        value = node.get_parameter(name).value
        if value is None:
            raise ConfigError(f'{name}: required parameter not set')
        if typing.get_origin(hint) is tuple:
            value = tuple(value)
        elif typing.get_origin(hint) is list:
            value = list(value)
        values[f.name] = value
    try:
        return cls(**values)
    except ConfigError as err:
        # validate() names the field; add the section so the parameter name is complete.
        raise ConfigError(f'{prefix}{err}') from err
    except (TypeError, ValueError) as err:
        raise ConfigError(f'{prefix.rstrip(".") or cls.__name__}: {err}') from err
