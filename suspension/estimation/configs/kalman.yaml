# Attitude Kalman filter design settings (suspension.estimation.kalman.KalmanSettings).
# The noise figures (Q, R, bias prior) come from the IMU preset, not from here.
initial_tilt_sigma_deg: 10.0     # prior pitch/roll 1-sigma at reset, deg
departure_gain: 1.0              # tilt-error sigma per unit of ||a| - g| / g
departure_hold_s: 0.25           # the departure used is the peak of the last this many seconds
departure_deadband_sigmas: 3.0   # departures below this many accel sigmas are sensor noise
gate_probability: 0.99           # chi-square(2) quantile beyond which innovations are down-weighted
gyro_density_floor: 8.7e-5       # rad/s/sqrt(Hz): best preset's 0.005 deg/s/sqrt(Hz)
accel_density_floor: 9.8e-4      # m/s^2/sqrt(Hz): best preset's 100 ug/sqrt(Hz)
bias_sigma_floor: 1.0e-4         # rad/s
max_rate_deg_s: 250.0            # a gyro reading above this (any axis) is a fault: not integrated, a gap
gap_rate_sigma_deg_s: 20.0       # chassis rate assumed over a gap (dropout, implausible reading), deg/s
