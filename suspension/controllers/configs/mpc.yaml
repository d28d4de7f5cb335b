# MPC settings, written by
#   python -m suspension.training.tuning mpc --protocol field --budget 40 --seed 0 --start suspension/controllers/configs/mpc_paper.yaml --prune --set horizon=25 --heights 0.32 0.29 0.26 --train-seeds 1000 1001 1002 1003 1004 1005 1006 1007
# optuna study runs/tuning/mpc_field_h25_study.db
# training cost 20.336, peak pitch 14.60, 14.62, 14.59, 14.59, 14.63, 14.63, 14.63, 14.60, 12.99, 13.01, 12.98, 12.98, 13.03, 13.03, 13.02, 12.99, 11.43, 11.45, 11.42, 11.42, 11.47, 11.46, 11.46, 11.42 deg, failures 0
# rescored after the Kalman filter moved to one correction per control period (the search ran before it; not searched
#   again): training cost 20.337, failures 0, by python -m suspension.training.tuning mpc --protocol field --budget 1
#   --seed 0 --start suspension/controllers/configs/mpc.yaml --out /tmp/mpc_rescore.yaml --study /tmp/mpc_rescore.db
horizon: 25
dt: null
q_pitch: 0.884158
q_roll: 100.0
q_contact: 1566.668609
r_effort: 54.919463
r_rate: 0.07748
rate_limit: 1.686344
reach_margin: 0.01
ramp_length: 0.094512
ramp_end: -0.050825
bias_decay: 0.244307
reference: plan
terminal: dare
solver: osqp
max_iter: 200
time_limit: 0.0
eps_abs: 0.0001
eps_rel: 0.0001
