"""Exception hierarchy of the planning package.

Every error the planner raises on purpose derives from :class:`PlanningError`, so callers can catch
one type. Input errors also derive from :class:`ValueError`.
"""

from __future__ import annotations


class PlanningError(Exception):
    """Base class of every error raised by :mod:`baseline.planning`."""


class InvalidOptions(PlanningError, ValueError):  # noqa: N818 (names agreed with the callers)
    """An options dataclass or constructor argument is out of its valid range."""


class StartInCollision(PlanningError, ValueError):  # noqa: N818 (names agreed with the callers)
    """The footprint of the start state touches a lethal cell."""


class GoalInCollision(PlanningError, ValueError):  # noqa: N818 (names agreed with the callers)
    """The footprint of the goal state touches a lethal cell."""


class OutOfMap(PlanningError, ValueError):  # noqa: N818 (names agreed with the callers)
    """A pose (or part of its footprint) lies outside the costmap."""
