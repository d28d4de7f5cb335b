# Soft Actor-Critic on suspension/StepTraversal-v0, the field protocol: the residual route (the policy shipped
# before the from-scratch one; its validation kept the untrained start, the PID itself, on 5 of 5 seeds).
# Each reset draws a training world (episode seeds 1000-9999, suspension/task/splits.py) and a step
# height; the periodic evaluation that keeps the best model runs on validation worlds (10000 up);
# reported numbers use the test worlds (0-999). The policy is a bounded, left/right-symmetric
# residual on the tuned PID: its zero action is the PID, bit for bit (tests/test_residual.py).
algo:
  learning_rate: 0.0003
  # The actor moves by smaller steps than the critics: the residual starts as the PID and should stay near it
  # while the critics are still wrong.
  actor_learning_rate: 0.0001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  tau: 0.01
  gamma: 0.995
  # 64 steps per env per rollout with one gSDE noise draw: exploration holds a correction for 1.3 s
  # instead of averaging 50 Hz noise away; 16 gradient steps per rollout.
  train_freq: 64
  gradient_steps: 16
  # A small initial entropy coefficient: the residual's zero action is already a good policy.
  ent_coef: auto_0.02
  net_arch: [128, 128]
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: true
env:
  protocol: field
  reward: shaped
  # The paper's four values plus link angles and rates; the residual adds the PID's command.
  observation: full
  height_range: [0.25, 0.32]
  act_distance: 1.2
  # The peak-pitch term (the harness's metric) outweighs the progress term: a faster climb earns
  # little over a level one.
  shaped:
    peak: 20.0
    progress: 10.0
  action:
    form: residual
    base: pid
    scale_deg: 1.5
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
  zero_init_actor: true
