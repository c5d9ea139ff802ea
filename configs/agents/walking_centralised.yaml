# The walking task, one centralised residual policy for both robots' legs (python -m agents.train --config THIS).
# Timesteps count one per 10 ms tick (both robots). The fault ranges are the task's defaults
# (agents.walking_task.SLIP and PUSH), fixed before any training: the base alone delivered 26/40
# on the tuning seeds 2000000-2000039 (python -m benchmarks.residual --tuning --episodes 40).
view: centralised
timesteps: 1000000
seed: 0
n_envs: 2
checkpoint_every: 100000
normalize_reward: true
task:
  path_length: 0.5
  speed: 0.05
  max_residual: 0.02
  goal_bonus: 10.0
ppo:
  n_steps: 2048
  batch_size: 512
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  exploration_std: 0.3
  net_arch: [64, 64]
