# Starting point of the MPC's second tuning stage: the first stage's result (configs/mpc.yaml history:
#   python -m suspension.controllers.tuning mpc --budget 40 --seed 0, from configs/mpc_start.yaml)
# with the PID's pose schedule as the effort reference and a hand-set r_effort of 1.
horizon: 50
q_pitch: 20.30753
q_roll: 100.0
q_contact: 1167.31727
r_effort: 1.0
r_rate: 1.42846
rate_limit: 5.60356
reach_margin: 0.01
ramp_length: 0.23752
ramp_end: -0.00096
bias_decay: 0.08976
terminal: dare
solver: osqp
max_iter: 200
time_limit: 0.0
eps_abs: 0.0001
eps_rel: 0.0001
reference: schedule
