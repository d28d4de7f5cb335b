# The second route with the PID as demonstrator: SAC beside 96 PID demonstrations (RLPD: every gradient batch half
# demonstrations, half the learner's own transitions; LayerNorm in the critics; suspension/training/rlpd.py). Chosen
# before its run, on training worlds only: in the learner's own task (acting from 1.2 m, a decision held for two
# 50 Hz periods) the PID pitches 15.18 deg on the 16 training worlds at 32 cm where the MPC pitches 17.85 (= the
# springs; python benchmarks/demos.py), so the PID can demonstrate in the shipped configuration's task unchanged:
# configs/sac.yaml's reward, observation, action, action repeat 2, curriculum and budget.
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
  demo_controller: pid
  demo_episodes: 96
  demo_ratio: 0.5
