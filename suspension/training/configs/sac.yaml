# Soft Actor-Critic on suspension/StepTraversal-v0: the shipped policy's configuration.
algo:
  # Critics learn at 3e-4, the cloned actor by small steps (3e-5). Every setting tried, this one too,
  # improves the clone in the first 2,500 steps after the freeze and then loses the climb (README):
  # the best periodic evaluation is the policy kept.
  learning_rate: 0.0003
  actor_learning_rate: 0.00003
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  # 64 steps per env per rollout with one gSDE noise draw: exploration holds a state-dependent
  # pose schedule for 1.3 s instead of averaging 50 Hz noise away; 16 gradient steps per rollout.
  train_freq: 64
  gradient_steps: 16
  # A small initial entropy coefficient: the default 1.0 would wash out the cloned behaviour first.
  ent_coef: auto_0.02
  net_arch: [128, 128]
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: true
env:
  reward: shaped
  # The paper's four values plus link angles and rates: the servo state the policy acts through.
  observation: full
  height_range: [0.25, 0.32]
  # Shorter than the harness's 3 m: the hands-off run-up to act_distance is all the
  # rover needs to reach speed, and it costs sim time, not learning.
  approach: 1.5
  act_distance: 1.2
train:
  timesteps: 20000
  seed: 0
  n_envs: 2
  eval_freq: 2500
  # Three noise seeds per held-out height: one episode per height picked lucky checkpoints.
  eval_episodes: 3
  eval_heights: [0.26, 0.29, 0.32]
  eval_seed: 1000
  # Learning from demonstrations (suspension/training/demos.py): 50 pid episodes on training
  # heights and seeds (20000 up) in the replay buffer, then 5000 behaviour-cloning steps of the
  # actor; SAC then trains on the shaped reward as usual.
  demo_controller: pid
  demo_episodes: 50
  bc_steps: 5000
  actor_freeze_steps: 10000
  bc_interleave: 16
  bc_decay_steps: 0
