# The second route: SAC learning beside the MPC's demonstrations (RLPD, Ball et al. 2023), reported beside the
# from-scratch policy, never replacing it. 96 MPC episodes on the curriculum's 16 training worlds at each of its
# 6 heights stay in a buffer of their own, and every gradient batch is half of them and half the learner's own
# transitions (symmetric sampling), with LayerNorm in the critics (suspension/training/rlpd.py). Deciding every
# 50 Hz period: the MPC is a 50 Hz controller, and held for two periods it pitches like the springs (on the 16
# training worlds at 32 cm: 17.85 deg held, 15.75 every period; python benchmarks/demos.py). Otherwise the shipped
# configuration's task (configs/sac.yaml): the v1 reward with 0.4 per degree, absolute symmetric link targets,
# the same curriculum, 80k decisions with an update each, validation worlds 10000-10009 keeping the checkpoint.
algo:
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  net_arch: [256, 256]
  use_sde: false
  use_sde_at_warmup: false
  critic_layer_norm: true
env:
  protocol: field
  reward: v1
  observation: scaled
  act_distance: 1.2
  action_repeat: 1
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
  demo_controller: mpc
  demo_episodes: 96
  demo_ratio: 0.5
