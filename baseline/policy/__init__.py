"""The paper's pipeline as a scripted policy (``ScriptedPolicy``), its options and its parts.

Parts: :mod:`.options` (``ScriptedPolicyOptions``, ``default_stage_options``), :mod:`.overrides`
(options from ``KEY=VALUE`` text), :mod:`.status` (``Phase``, ``PolicyStatus``),
:mod:`.pair_estimate`, :mod:`.pair_map`, :mod:`.handover`, :mod:`.head_scan`, and
:mod:`.scripted`, the composer.
"""

from baseline.policy.options import (
    PAIR_ESTIMATES,
    ROBOT2_YAW,
    STAGES,
    SYNC_MODES,
    ScriptedPolicyOptions,
    default_stage_options,
)
from baseline.policy.overrides import override_options, override_pairs
from baseline.policy.scripted import AGENTS, ScriptedPolicy
from baseline.policy.status import Phase, PolicyStatus

__all__ = [
    "AGENTS",
    "PAIR_ESTIMATES",
    "ROBOT2_YAW",
    "STAGES",
    "SYNC_MODES",
    "Phase",
    "PolicyStatus",
    "ScriptedPolicy",
    "ScriptedPolicyOptions",
    "default_stage_options",
    "override_options",
    "override_pairs",
]
