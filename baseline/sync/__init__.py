"""Synchronisation stages: synchronised reflections (Eqs. 8-10) and visual feedback (Eqs. 11-15).

* :class:`Reflection` (hands' kinematics + both fused poses -> chest velocity of robot i),
* :class:`MaskBuilder` (rendering + segmentation -> grey-background reference cut-out),
* :class:`VisualFeedback` (camera image -> displacement of the other robot, two half velocities).
"""

from baseline.sync.mask import MaskBuilder, MaskOptions, ReferenceMask, robot_mask
from baseline.sync.reflection import (
    GraspOffsets,
    HandPoses,
    Reflection,
    ReflectionOptions,
    ReflectionResult,
    object_from_hands,
    pair_grasp_offsets,
)
from baseline.sync.visual_feedback import (
    HomographyDecomposer,
    ReferencePlane,
    VisualFeedback,
    VisualFeedbackOptions,
    VisualFeedbackResult,
)

__all__ = [
    "GraspOffsets",
    "HandPoses",
    "HomographyDecomposer",
    "MaskBuilder",
    "MaskOptions",
    "ReferenceMask",
    "ReferencePlane",
    "Reflection",
    "ReflectionOptions",
    "ReflectionResult",
    "VisualFeedback",
    "VisualFeedbackOptions",
    "VisualFeedbackResult",
    "object_from_hands",
    "pair_grasp_offsets",
    "robot_mask",
]
