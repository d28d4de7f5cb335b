# MPC settings, written by
#   python -m suspension.training.tuning mpc --budget 80 --seed 0 --heights 0.26 0.29 0.31 --train-seeds 1000
# optuna study runs/tuning/mpc_study.db
# training cost 19.851, peak pitch 11.42, 12.99, 14.06 deg, failures 0
horizon: 50
dt: null
q_pitch: 0.281777
q_roll: 100.0
q_contact: 21173.261622
r_effort: 0.233819
r_rate: 0.699928
rate_limit: 6.192522
reach_margin: 0.01
ramp_length: 0.127118
ramp_end: 0.214524
bias_decay: 0.853514
reference: plan
terminal: dare
solver: osqp
max_iter: 200
time_limit: 0.0
eps_abs: 0.0001
eps_rel: 0.0001
