# Terrain settings (face gate, levelling springs), written by
#   python -m suspension.training.tune_terrain --budget 24 --jobs 2
# training worlds: terrain protocol seeds 1008-1079 (train split), host: the shipped PID
# cost -8.310, worlds lost against the springs 0; per family, mean peak pitch/roll minus the springs', deg:
#   flat +0.01/+0.01, step -2.37/-1.15, drop +0.06/-0.05, asymmetric-step +0.33/-4.58, ditch -0.87/+0.04, steps -0.76/-0.01, slope +0.17/-0.27, rough +0.01/-0.01, rocks -0.71/-0.06
gate: true
min_height: 0.05
drops: true
symmetry: 0.35
plateau: 0.6
decide_distance: 1.0
spring_rate: 50.0
spring_damping: 5.0
pitch_kp: 0.4254233263649374
pitch_ki: 0.04464190023824811
roll_kp: 0.820930779321927
roll_ki: 1.2405179504937545
deadband_deg: 1.76812405893741
limit_deg: 30.0
