"""Errors of the zones package."""

from ros_cw_safety.errors import ConfigError


class ZonesFileError(ConfigError):
    """
    A zones YAML that cannot be used (invalid polygon, unknown category, wrong frame, empty).

    A ConfigError, so the geofence node refuses to start with one clear line and exit code 2.
    """
