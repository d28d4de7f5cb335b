# The paper-protocol tuning that configs/pid.yaml shipped before the field tuning (kept as that
# search's first trial: python -m suspension.training.tuning pid --protocol field --start THIS_FILE),
# converted to the corrected pitch and roll mix signs (pid.py's docstring, Signs): mixes flipped and
# gain knots negated, so inside the climb window (|d| <= ff_range) it commands what it did; beyond it
# (flat ground) its feedback now levels the chassis instead of running away. The header below is
# the original's; its command, rerun now, starts from the converted configs/pid_start.yaml.
# PID settings, written by
#   python -m suspension.training.tuning pid --budget 150 --seed 0 --heights 0.26 0.29 0.31 --train-seeds 1000
# optuna study runs/tuning/pid_study.db
# training cost 20.195, peak pitch 11.94, 13.17, 14.19 deg, failures 0
kp: 0.2704258378987526
ki: 0.1026116039179836
kd: 0.052424012202264766
roll_kp: 1.0
roll_ki: 0.3
roll_kd: 0.05
pitch_mix_front: -1.0
pitch_mix_rear: 1.0
roll_mix_front: -1.0
roll_mix_rear: -1.0
integral_limit: 0.3
rate_filter_tau: 0.02
rate_limit: 8.0
gain_distance:
- -0.8
- -0.3
- 0.3
- 0.9
gain_knots:
- -0.6895246543577638
- -0.9646927021063232
- -1.1164413755110276
- -1.0659094671457328
ff_distance:
- -1.0
- -0.4
- -0.25
- 0.18
- 0.28
- 0.38
- 0.55
- 0.65
- 0.85
- 1.0
ff_front_deg:
- -33.93201714016231
- -33.02051062634976
- -35.32581476284957
- -36.255108004551445
- -28.925462680327197
- -30.03765540318856
- 30.137384429668586
- 14.486974763099006
- 21.54761201361883
- 13.067794081138075
ff_rear_deg:
- -34.89662058653129
- -26.7684321039709
- -13.109619086458967
- -17.64932768489897
- -25.03586633445989
- -12.225762341886528
- -26.731574913871036
- -22.339813744200576
- -1.3077118301164121
- 17.812298871138122
ff_height_ref: 0.32
ff_range: 1.5
