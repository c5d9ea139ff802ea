# The pipeline's choices where they differ from each stage's own defaults
# (baseline.policy.default_stage_options; the reasons are in docs/decisions.md).
# Loading this file gives ScriptedPolicyOptions() exactly (a test checks it); copy it to try
# variants: python -m evaluation.evaluate --policy-config configs/baseline/MINE.yaml
planner:
  lattice:
    joint_limit_steps: 0      # no relative angles: the arms hold the table rigidly (hand_task false)
  time_limit: .inf            # an expansion budget, not a wall-clock limit: the same on any machine
  max_expansions: 150000
  heuristic_shrink_tolerance: 400
  trajectory:
    v1_max: 0.06              # [m/s], below the footsteps' limits
    v2_max: 0.06
    omega_max: 0.3            # [rad/s]
    lateral_max: 0.03         # [m/s]
walking:
  hand_task: false            # the arms hold their posture and follow the torso
mapping:
  obstacle_min_height: 0.12   # [m]
  ground_max_height: 0.05     # [m]
  mode: log_odds
visual_odometry:
  lk_backward_px: 2.0
  depth_weight: 3.0
fusion:
  max_innovation: [0.015, 0.030]   # [m, rad]
