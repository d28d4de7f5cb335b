# Soft Actor-Critic from scratch on the field protocol: absolute link targets (the paper's action), no
# residual, no demonstrations, the actor's usual random start. The route docs/training.md reports as failed.
algo:
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  tau: 0.01
  gamma: 0.995
  # 64 steps per rollout with one gSDE noise draw: exploration holds a pose for 1.3 s.
  train_freq: 64
  gradient_steps: 16
  ent_coef: auto
  net_arch: [128, 128]
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: true
env:
  protocol: field
  reward: shaped
  observation: full
  height_range: [0.25, 0.32]
  act_distance: 1.2
  # The peak-pitch term (the harness's metric) outweighs the progress term: a faster climb earns
  # little over a level one.
  shaped:
    peak: 20.0
    progress: 10.0
  action:
    form: absolute
    symmetric: true
train:
  timesteps: 30000
  seed: 0
  n_envs: 1
  eval_freq: 5000
  eval_heights: [0.29, 0.32]
  eval_seed: 10000
  eval_episodes: 10
  # The untrained policy is a candidate too (with zero_init_actor and the residual: the PID itself).
  eval_at_start: true
