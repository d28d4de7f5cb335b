# Hand-set starting point of the MPC tuning (python -m suspension.training.tuning mpc --start this file).
horizon: 50
q_pitch: 100.0
q_roll: 100.0
q_contact: 300.0
r_effort: 0.05
r_rate: 2.0
rate_limit: 6.0
reach_margin: 0.01
ramp_length: 0.3
ramp_end: 0.0
reference: plan
terminal: dare
solver: osqp
max_iter: 200
time_limit: 0.0
eps_abs: 1.0e-4
eps_rel: 1.0e-4
