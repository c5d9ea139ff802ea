"""Exceptions of the perception and synchronisation stages.

They belong to the package-wide hierarchy of :mod:`baseline.errors`: :class:`PerceptionError`
derives from ``BaselineError``; invalid options also derive from ``OptionsError`` (so from
``ValueError``), bad inputs from ``ValueError`` and misuse from ``RuntimeError``.
"""

from __future__ import annotations

from baseline.errors import BaselineError, OptionsError


class PerceptionError(BaselineError):
    """Base class of every error raised by ``baseline.perception`` and ``baseline.sync``."""


class PerceptionConfigError(PerceptionError, OptionsError):
    """An option with an invalid value (negative gain, empty band, unknown method...)."""


class PerceptionInputError(PerceptionError, ValueError):
    """An input with a wrong shape, dtype, or a non-finite value."""


class PerceptionStateError(PerceptionError, RuntimeError):
    """A stage used in the wrong order, or initialised from data it cannot work with."""
