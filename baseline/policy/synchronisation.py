"""The synchronisation stage: each robot's chest velocity correction from its hands and camera.

Reflection (Eqs. 8-10): each robot measures the table from its own hands and corrects toward the
synchronised grasp; visual feedback (Eqs. 11-15): robot 1's camera measure of robot 2's
displacement, split into a velocity for each robot.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baseline.policy.status import AGENTS
from baseline.sync.reflection import (
    HandPoses,
    Reflection,
    ReflectionOptions,
    object_from_hands,
    pair_grasp_offsets,
)
from envs import geometry as geo


class PairSync:
    """Both robots' reflection, from their grasp at the synchronised start.

    Args:
        chest: per robot, its chest kinematics at the start (the hands' poses).
        options: the reflection's options.
    """

    def __init__(self, chest: dict[str, Any], options: ReflectionOptions) -> None:
        hands = {a: HandPoses(chest[a].left_hand, chest[a].right_hand) for a in AGENTS}
        grasp_r1, grasp_r2 = pair_grasp_offsets(hands["r1"], hands["r2"], geo.PELVIS_TO_TABLE_CENTRE)
        self.reflection = {
            "r1": Reflection(grasp_r1, grasp_r2, options),
            "r2": Reflection(grasp_r2, grasp_r1, options),
        }

    def velocities(
        self, chest: dict[str, Any], fused: dict[str, np.ndarray], vf_result: Any, visual: bool
    ) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        """Per robot, ``(reflection velocity, visual-feedback velocity or None)`` (vx, vy, wz).

        Args:
            chest: per robot, its chest kinematics from this tick's encoders.
            fused: per robot, its fused pose in the map frame [m, m, rad].
            vf_result: the last visual-feedback result (None before the first).
            visual: use the visual feedback (``sync="reflection+visual"``).
        """
        # The table in each chest frame from that robot's hands (Eq. 8), once per robot.
        hands = {a: HandPoses(chest[a].left_hand, chest[a].right_hand) for a in AGENTS}
        table_in = {a: object_from_hands(hands[a], self.reflection[a].grasp_i) for a in AGENTS}
        camera: dict[str, Any] = {a: None for a in AGENTS}
        if vf_result is not None and vf_result.valid and visual:
            camera = {
                "r1": np.array(vf_result.velocity_observer),
                "r2": np.array(vf_result.velocity_observed),
            }
        out = {}
        for a, b in (("r1", "r2"), ("r2", "r1")):
            r = self.reflection[a].update_objects(table_in[a], table_in[b], fused[a], fused[b])
            out[a] = (np.array(r.velocity), camera[a])
        return out
