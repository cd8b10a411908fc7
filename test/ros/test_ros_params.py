"""Config dataclasses become typed, described, validated ROS parameters."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from ros_cw_safety.config import meta, validate
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.ros.params import declare_config


@dataclass(frozen=True)
class GroundCfg:
    max_slope_deg: float = field(default=15.0, metadata=meta('Max slope.', min=0.0, max=60.0))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class DemoCfg:
    voxel_size_m: float = field(default=0.2, metadata=meta('Voxel edge.', min=0.01))
    min_points: int = field(default=5, metadata=meta('Min points.', min=1))
    mode: str = field(default='first', metadata=meta('Stamp at.', choices=('first', 'last')))
    enabled: bool = field(default=True, metadata=meta('On.'))
    ground: GroundCfg = field(default_factory=GroundCfg)

    def __post_init__(self) -> None:
        validate(self)


@pytest.fixture
def make_node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=1)
    nodes = []

    def make(**overrides):
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        node = rclpy.create_node('cfg_test', context=ctx, parameter_overrides=params)
        nodes.append(node)
        return node

    yield make
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def test_defaults_are_declared_with_types_descriptions_and_ranges(make_node) -> None:
    node = make_node()
    cfg = declare_config(node, DemoCfg)
    assert cfg == DemoCfg()
    desc = node.describe_parameter('voxel_size_m')
    assert desc.type == ParameterType.PARAMETER_DOUBLE
    assert desc.description == 'Voxel edge.'
    assert desc.floating_point_range[0].from_value == pytest.approx(0.01)
    assert node.describe_parameter('ground.max_slope_deg').floating_point_range[0].to_value == 60
    assert 'One of: first, last' in node.describe_parameter('mode').description


def test_overrides_reach_nested_sections(make_node) -> None:
    cfg = declare_config(make_node(**{'ground.max_slope_deg': 30.0, 'min_points': 9}), DemoCfg)
    assert cfg.ground.max_slope_deg == 30.0 and cfg.min_points == 9


@pytest.mark.parametrize(
    ('overrides', 'match'),
    [
        ({'voxel_size_m': 0.0}, r'^voxel_size_m: invalid value'),
        ({'voxel_size_m': 'big'}, r'^voxel_size_m: wrong type'),
        ({'ground.max_slope_deg': 80.0}, r'^ground\.max_slope_deg: invalid value'),
        ({'mode': 'middle'}, r"^mode: must be one of first, last, got 'middle'"),
        ({'min_points': 0}, r'^min_points: invalid value'),
    ],
)
def test_bad_values_are_config_errors_naming_the_parameter(make_node, overrides, match) -> None:
    with pytest.raises(ConfigError, match=match):
        declare_config(make_node(**overrides), DemoCfg)


def test_validate_refuses_non_finite_and_wrong_types_without_ros() -> None:
    with pytest.raises(ConfigError, match='voxel_size_m: must be finite'):
        DemoCfg(voxel_size_m=float('nan'))
    with pytest.raises(ConfigError, match='enabled: expected true or false'):
        DemoCfg(enabled=1)
    assert isinstance(DemoCfg(voxel_size_m=1).voxel_size_m, float)
