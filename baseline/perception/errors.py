"""Exceptions of the perception and synchronisation stages.

``baseline/errors.py`` (the package-wide ``BaselineError``) did not exist when these stages were
written, so they have their own base, :class:`PerceptionError`. Concrete classes also derive from
the matching built-in (``ValueError`` or ``RuntimeError``) so callers that only expect those still
catch them.
"""

from __future__ import annotations


class PerceptionError(Exception):
    """Base class of every error raised by ``baseline.perception`` and ``baseline.sync``."""


class PerceptionConfigError(PerceptionError, ValueError):
    """An option with an invalid value (negative gain, empty band, unknown method...)."""


class PerceptionInputError(PerceptionError, ValueError):
    """An input with a wrong shape, dtype, or a non-finite value."""


class PerceptionStateError(PerceptionError, RuntimeError):
    """A stage used in the wrong order, or initialised from data it cannot work with."""
