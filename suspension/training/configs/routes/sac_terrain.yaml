# SAC from scratch on the terrain distribution: the shipped configuration (configs/sac.yaml) with half of the
# resets a world of the terrain protocol (a training seed's family: flat, step, drop, asymmetric step, ditch,
# steps, slope, rough or rocks, with its own drawn parameters) and half the curriculum's square step. Most
# families have no face to take over at, so the policy acts from the start of every episode (act_distance 50,
# the no-face sentinel: the run-up is part of the episode, and no run-up is pooled). Validation adds 18
# terrain worlds (seeds 10000-10017, two of each family) to the 20 step episodes.
algo:
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  net_arch: [256, 256]
  use_sde: false
  use_sde_at_warmup: false
env:
  protocol: field
  reward: v1
  observation: scaled
  act_distance: 50.0
  action_repeat: 2
  pool: 0
  terrain_share: 0.5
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
  eval_terrain_worlds: 18
