# The shipped configuration's route not taken (suspension/training/configs/sac.yaml): SAC from scratch on
# suspension/StepTraversal-v1 deciding every 50 Hz period, with the v1 reward's default peak weight (0.25 per
# degree). On validation worlds 10000-10009 it scored below the shipped configuration at every equal wall time
# from 20k steps on (docs/training.md).
algo:
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  # One gradient step per env step (SB3's default, the paper's).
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
  act_distance: 1.2
  action_repeat: 1
  pool: 512
  v1:
    peak: 0.25
  curriculum:
    levels: 6
    low: 0.12
    high: 0.32
    worlds: 16
  action:
    form: absolute
    symmetric: true
train:
  timesteps: 100000
  seed: 0
  n_envs: 1
  eval_freq: 10000
  eval_heights: [0.29, 0.32]
  eval_seed: 10000
  eval_episodes: 10
