# MPC settings, written by
#   python -m suspension.training.tuning mpc --protocol field --budget 40 --seed 0 --start suspension/controllers/configs/mpc_paper.yaml --prune --heights 0.32 0.29 0.26 --train-seeds 1000 1001 1002 1003 1004 1005 1006 1007
# optuna study runs/tuning/mpc_field_study.db
# training cost 20.352, peak pitch 14.61, 14.62, 14.59, 14.60, 14.63, 14.63, 14.63, 14.60, 12.99, 13.01, 12.98, 12.99, 13.03, 13.03, 13.03, 13.32, 11.43, 11.45, 11.43, 11.42, 11.47, 11.46, 11.46, 11.42 deg, failures 0
horizon: 50
dt: null
q_pitch: 0.421488
q_roll: 100.0
q_contact: 45.457794
r_effort: 5.302954
r_rate: 0.0526
rate_limit: 1.573099
reach_margin: 0.01
ramp_length: 0.108573
ramp_end: 0.018572
bias_decay: 0.001696
reference: plan
terminal: dare
solver: osqp
max_iter: 200
time_limit: 0.0
eps_abs: 0.0001
eps_rel: 0.0001
