"""The one exception hierarchy of the ``baseline`` package.

Every error the scripted pipeline raises derives from :class:`BaselineError`. Errors about bad
inputs also derive from :class:`ValueError`; solver failures derive from :class:`RuntimeError`.
"""

from __future__ import annotations


class BaselineError(Exception):
    """Base class of every error raised by ``baseline``."""


class OptionsError(BaselineError, ValueError):
    """An options dataclass with an invalid value (raised by the constructors)."""


class TrajectoryError(BaselineError, ValueError):
    """A malformed reference trajectory (bad shape, non-increasing times, NaN)."""


class QPError(BaselineError, RuntimeError):
    """A whole-body QP that could not be solved and for which no safe fallback exists."""


class EstimationError(BaselineError, RuntimeError):
    """State estimation from the robot's observations failed (for example no foot in contact)."""
