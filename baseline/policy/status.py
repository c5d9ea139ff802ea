"""What the pipeline is doing: its phase and counters (logs and evaluation; no ground truth)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

AGENTS = ("r1", "r2")
"""The robots, in the env's order (``cotransport_v1``'s agents)."""


class Phase(StrEnum):
    """The pipeline's phase (a ``StrEnum``: equal to its lower-case name)."""

    LOOKING = "looking"
    """Mapping before the first plan (and turning the heads once)."""
    WALKING = "walking"
    """Following a plan."""
    ARRIVED = "arrived"
    """The plan is walked; the arrival is checked against the goal."""
    STOPPED = "stopped"
    """No safe path: the pair stands and tries a fresh plan every ``replan_period``."""


@dataclass
class PolicyStatus:
    """What the pipeline is doing (for logs and evaluation; no ground truth).

    Attributes:
        phase: the :class:`Phase`.
        fused_poses: fused torso pose of each robot in the map frame [m, rad].
        plans: number of plans made (first plan and replans).
        plan_results: every ``PlanResult``.
        reason: why the pipeline stopped ("" otherwise).
        visual_valid: per robot, the last visual odometry frame was valid.
        vf_valid: the last visual-feedback frame was valid.
        sync_velocity: per robot, the chest correction sent to the controller (vx, vy, wz).
        repositions: moves a stopped pair made to plan again (``ScriptedPolicyOptions.backoff_moves``
            and ``scan_moves``).
        head_scans: head scans a stopped pair made (``ScriptedPolicyOptions.head_scan``).
        goal_shift: how far the planned goal lies from the task's [m] (``goal_shifts``).
    """

    phase: Phase = Phase.LOOKING
    fused_poses: dict[str, np.ndarray] = field(default_factory=dict)
    plans: int = 0
    plan_results: list[Any] = field(default_factory=list)
    reason: str = ""
    visual_valid: dict[str, bool] = field(default_factory=dict)
    vf_valid: bool = False
    sync_velocity: dict[str, np.ndarray] = field(default_factory=dict)
    repositions: int = 0
    head_scans: int = 0
    goal_shift: float = 0.0
