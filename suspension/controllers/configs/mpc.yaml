# MPC settings (second tuning stage; see suspension/controllers/tuning.py), written by
#   python -m suspension.controllers.tuning mpc --budget 40 --seed 2 --heights 0.26 0.29 0.31 --train-seeds 1000 --start suspension/controllers/configs/mpc_schedule_start.yaml
# training cost 20.277, peak pitch 12.17, 13.32, 14.14 deg, failures 0
horizon: 50
q_pitch: 1.30331
q_roll: 100.0
q_contact: 2794.42257
r_effort: 0.70976
r_rate: 53.66614
rate_limit: 6.18242
reach_margin: 0.01
ramp_length: 0.12475
ramp_end: 0.05606
bias_decay: 0.08334
reference: schedule
terminal: dare
solver: osqp
max_iter: 200
time_limit: 0.0
eps_abs: 0.0001
eps_rel: 0.0001
