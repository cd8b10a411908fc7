"""Errors shared by every layer of ros_cw_safety."""


class CwSafetyError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(CwSafetyError, ValueError):
    """
    An invalid configuration value.

    Raised at start-up; nodes turn it into one clear log line and a non-zero exit.
    The message names the offending field (``section.field``) and the rule it broke.
    """


# Exit code of a process whose configuration is invalid: restarting cannot help, so the
# bring-up does not retry it.
EXIT_CONFIG_ERROR = 2


class BagError(CwSafetyError):
    """A rosbag2 that cannot be read or written (the message names the bag and the cause)."""


class BagNotFoundError(BagError, FileNotFoundError):
    """The bag path does not exist or holds no rosbag2 storage file."""


class BagCorruptError(BagError):
    """A bag whose metadata and storage files are damaged beyond salvage."""
