# PPO from scratch on suspension/StepTraversal-v1, for comparison with SAC: the shipped SAC's task and
# budget in decisions (on-policy: rollouts of 1024 decisions, 10 epochs each; docs/training.md).
algo:
  learning_rate: 0.0003
  n_steps: 1024
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  net_arch: [64, 64]
env:
  protocol: field
  reward: v1
  observation: scaled
  act_distance: 1.2
  # A decision every second 50 Hz period: twice the simulated time per gradient step, half the horizon.
  action_repeat: 2
  pool: 512
  v1:
    peak: 0.4
  curriculum:
    levels: 6
    low: 0.12
    high: 0.32
    worlds: 16
  action:
    form: absolute
    symmetric: true
train:
  timesteps: 80000
  seed: 0
  n_envs: 1
  eval_freq: 10000
  eval_heights: [0.29, 0.32]
  eval_seed: 10000
  eval_episodes: 10
