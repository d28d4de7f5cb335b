# The shipped configuration (configs/sac.yaml) with [128, 128] networks for 120k decisions instead of [256, 256] for
# 80k: an update of the smaller networks costs about half (17 against 35 ms here, one thread, beside another run),
# so 1.5 times the updates fit the same wall time. Run on seed 0, scored on validation worlds 10000-10009 only
# against the shipped configuration's seed 0.
algo:
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  # One gradient step per decision (SB3's default, the paper's).
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  net_arch: [128, 128]
  use_sde: false
  use_sde_at_warmup: false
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
  timesteps: 120000
  seed: 0
  n_envs: 1
  eval_freq: 10000
  eval_heights: [0.29, 0.32]
  eval_seed: 10000
  eval_episodes: 10
