# Hand-made starting point of the PID tuning (python -m suspension.training.tuning pid --start this file).
# Its gain knots are negative: inside the climb window the loop pushes the pitch along, as the hand-made
# schedule did before the pitch mix's sign was corrected (pid.py's docstring, Signs).
kp: 0.3
ki: 0.1
kd: 0.03
roll_kp: 1.0
roll_ki: 0.3
roll_kd: 0.05
gain_distance: [-0.8, -0.3, 0.3, 0.9]
gain_knots: [-1.0, -1.0, -1.0, -1.0]
ff_distance: [-1.0, -0.4, -0.25, 0.18, 0.28, 0.38, 0.55, 0.65, 0.85, 1.0]
ff_front_deg: [-35.0, -35.0, -37.0, -37.0, -37.0, -37.0, 37.0, 37.0, 37.0, 0.0]
ff_rear_deg: [-32.0, -32.0, -9.0, -9.0, -22.0, -22.0, -12.0, -12.0, 0.0, 0.0]
