# DDPG from scratch on suspension/StepTraversal-v1, for comparison with SAC: the shipped SAC's task and
# budget, one gradient step per decision (docs/training.md).
algo:
  learning_rate: 0.001
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  action_noise: 0.2
  net_arch: [256, 256]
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
