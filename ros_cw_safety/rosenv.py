"""
The ROS environment of every process of the graph (pure: no rclpy).

Sets the domain, localhost-only discovery and the Fast DDS profile with the 8 MiB
shared-memory segment (config/fastdds.xml) that big PointCloud2 revolutions need.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Mapping

from ros_cw_safety.errors import ConfigError

DISCOVERY_RANGES = {
    'localhost': 'LOCALHOST',
    'subnet': 'SUBNET',
    'off': 'OFF',
    'system_default': 'SYSTEM_DEFAULT',
}


def config_dir() -> Path:
    """
    Folder of the shipped config files.

    Looked up as: $CW_SAFETY_CONFIG_DIR, the source checkout's config/ (pip -e), then the
    installed share/ros_cw_safety/config (pip install, colcon).
    """
    env = os.environ.get('CW_SAFETY_CONFIG_DIR')
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parent.parent / 'config')
    candidates.append(Path(sys.prefix) / 'share' / 'ros_cw_safety' / 'config')
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory('ros_cw_safety')) / 'config')
    except Exception:  # noqa: BLE001 - ament index absent outside a colcon install
        pass
    for c in candidates:
        if (c / 'fastdds.xml').is_file():
            return c
    msg = f'config folder with fastdds.xml not found (looked in {", ".join(map(str, candidates))})'
    raise ConfigError(msg)


def ros_environment(
    domain_id: int,
    discovery_range: str = 'localhost',
    fastdds_profile: str | Path | None = None,
    base: Mapping[str, str] | None = None,
) -> dict[str, str]:
    """Environment for a graph process: domain, discovery range, RMW and Fast DDS profile."""
    if not 0 <= domain_id <= 232:
        raise ConfigError(f'bringup.domain_id: must be within 0..232, got {domain_id}')
    if discovery_range not in DISCOVERY_RANGES:
        msg = f'bringup.discovery_range: must be one of {", ".join(DISCOVERY_RANGES)}'
        raise ConfigError(f'{msg}, got {discovery_range!r}')
    env = dict(os.environ if base is None else base)
    profile = Path(fastdds_profile) if fastdds_profile else config_dir() / 'fastdds.xml'
    if not profile.is_absolute():
        profile = config_dir() / profile
    if not profile.is_file():
        raise ConfigError(f'bringup.fastdds_profile: {profile} does not exist')
    env.update(
        {
            'ROS_DOMAIN_ID': str(domain_id),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': DISCOVERY_RANGES[discovery_range],
            'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile),
            'FASTDDS_DEFAULT_PROFILES_FILE': str(profile),
            'PYTHONUNBUFFERED': '1',
            'RCUTILS_COLORIZED_OUTPUT': '0',
        }
    )
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; the range above replaces it
    return env
