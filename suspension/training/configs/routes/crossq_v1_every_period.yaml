# CrossQ from scratch on suspension/StepTraversal-v1 deciding every 50 Hz period with the v1 reward's default
# peak weight (0.25 per degree): the task of the route sac_v1_every_period.yaml, run once (seed 0) beside it
# and stopped after 30k steps (docs/training.md).
algo:
  learning_rate: 0.001
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  net_arch: [256, 256]
  critic_arch: [256, 256]
  policy_delay: 3
  renorm_warmup_steps: 5000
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
  timesteps: 80000
  seed: 0
  n_envs: 1
  eval_freq: 10000
  eval_heights: [0.29, 0.32]
  eval_seed: 10000
  eval_episodes: 10
