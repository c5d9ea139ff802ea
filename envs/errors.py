"""The one exception hierarchy of the ``envs`` package.

Every error the simulation raises on bad input derives from :class:`CotransportError`; the concrete
classes also derive from :class:`ValueError` so that callers who only expect a ``ValueError`` still
catch them.
"""

from __future__ import annotations


class CotransportError(Exception):
    """Base class of every error raised by ``envs``."""


class ConfigError(CotransportError, ValueError):
    """An unknown option, or an option with an invalid value."""


class MapError(CotransportError, ValueError):
    """A malformed or infeasible map (YAML, ROS map_server files, or a map spec)."""


class SceneError(CotransportError, ValueError):
    """A scene that cannot be built (for example an obstacle outside the room)."""


class ActionError(CotransportError, ValueError):
    """An action with a wrong shape, a NaN or an infinite value, or for an unknown agent."""
