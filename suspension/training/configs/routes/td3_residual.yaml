# TD3 on suspension/StepTraversal-v0 (the residual route), for comparison with SAC: the same task (the field protocol's
# training worlds, the symmetric residual on the PID), the same budget and update rate.
algo:
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.995
  train_freq: 64
  gradient_steps: 16
  action_noise: 0.3
  policy_delay: 2
  net_arch: [128, 128]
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
