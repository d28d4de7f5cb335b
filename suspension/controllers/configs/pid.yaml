# PID settings, written by
#   python -m suspension.training.tuning pid --protocol field --budget 93 --seed 0 --start suspension/controllers/configs/pid_paper.yaml --prune --span 0.1 --heights 0.32 0.29 0.26 --train-seeds 1000 1001 1002 1003 1004 1005 1006 1007
# optuna study runs/tuning/pid_field_study.db (93 trials in all, the --budget above: trials stored count towards it;
#   --budget 150 was the paper-protocol search's, behind pid_paper.yaml)
# training cost 20.631, peak pitch 14.61, 14.68, 14.62, 14.61, 14.62, 14.71, 14.64, 14.66, 13.22, 13.11, 13.33, 13.24, 13.10, 13.24, 13.16, 13.33, 12.01, 11.83, 12.12, 12.01, 11.78, 11.98, 11.86, 12.10 deg, failures 0
# rescored after the anti-windup fix for negative gain knots (the search ran before it): training cost 20.635,
#   failures 0 (pid_paper.yaml, the first trial: 20.957)
# rescored after the Kalman filter moved to one correction per control period (the search ran before it; not searched
#   again): training cost 20.706, failures 0, by python -m suspension.training.tuning pid --protocol field --budget 1
#   --seed 0 --start suspension/controllers/configs/pid.yaml --out /tmp/pid_rescore.yaml --study /tmp/pid_rescore.db
kp: 0.2539968665728881
ki: 0.05134586628678284
kd: 0.05784680825426077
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
- -0.9693571536640356
- -1.36143958530772
- -1.6191004055852916
- -1.4937121232814794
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
- -35.77396910255064
- -29.661172134885533
- -33.8228115994488
- -32.8946824133
- -26.46146033737638
- -23.732309461586233
- 35.69157813632605
- 20.844638872989396
- 14.617658169620686
- 8.64503380973119
ff_rear_deg:
- -33.00199934898682
- -21.86590635289849
- -16.07420870156106
- -18.220992489803383
- -30.34809888797793
- -16.572081948930204
- -29.8143825929934
- -24.067184442469593
- -5.869371010112179
- 23.6414646267666
ff_height_ref: 0.32
ff_range: 1.5
