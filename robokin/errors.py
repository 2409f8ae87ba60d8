"""The one exception root of the ``robokin`` package and its families.

Every error a user can cause (a bad config, a bad argument, an unreachable target) is a
:class:`RobokinError`; the CLI prints its message on one line and exits non-zero, never a traceback.
"""

from __future__ import annotations


class RobokinError(Exception):
    """Root of every error robokin raises on purpose."""


class ConfigError(RobokinError):
    """An arm config that cannot be used: names the file, the line, the key path and the bad value."""

    def __init__(self, message: str, *, path: str | None = None, key: str | None = None,
                 line: int | None = None) -> None:
        self.path = path
        self.key = key
        self.line = line
        self.detail = message
        where = ""
        if path:
            where = f"{path}:{line}: " if line else f"{path}: "
        if key:
            where += f"{key}: "
        super().__init__(where + message)


class JointValueError(RobokinError):
    """Joint values of the wrong count, non-finite, or outside the joint limits."""


class TargetError(RobokinError):
    """A target that is malformed (wrong shape, not finite)."""
