# Soft Actor-Critic from scratch on suspension/StepTraversal-v1, the field protocol: the shipped policy's
# configuration. Absolute link targets (the paper's action, rear and front alike on both sides), no classical
# controller anywhere in the policy, a random initial actor. The v1 reward ranks any crossing above any
# failure (a stall is a terminal failure), the observation is scaled to about one and carries the terrain
# preview, each reset restores its run-up from the pool, and a curriculum raises each training world's step
# from 12 to 32 cm as it is crossed (docs/training.md). Chosen on validation worlds 10000-10009 only: against
# the same configuration deciding every period with a peak weight of 0.25, this one (every second period,
# 0.4 per degree) scored better at equal wall time (about 20 min: 20/20 at 15.33 deg mean
# against 18/20 at 17.0 deg) and at every evaluation from 20k decisions on.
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
  net_arch: [256, 256]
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
  timesteps: 80000
  seed: 0
  n_envs: 1
  eval_freq: 10000
  eval_heights: [0.29, 0.32]
  eval_seed: 10000
  eval_episodes: 10
