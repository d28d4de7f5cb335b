# The field protocol's world (below, the same ranges) on a terrain family per episode seed: the families
# in turn (seed modulo their count), each family's parameters drawn from the ranges stated and argued in
# suspension/task/terrains.py. (mem): a figure from the project's shared reference notes that could not
# be checked against a stored source, or an assumption; change it here, every run prints and records it.
name: terrain
description: the field protocol's world on every terrain family in turn (flat, step, drop, asymmetric step, ditch, steps, slope, ISO 8608 rough road, rocks), each family's parameters drawn per episode seed

# Terrain perception: a rover in the field has no map, it scans (an Ouster OS0-class lidar fan).
perception: lidar

# Wheel-terrain sliding friction. Rubber on dry concrete or rock about 0.6-0.85, a tyre's peak on
# dry pavement up to about 1.0; dust or damp brings it down to about 0.6 (mem: engineering-handbook
# figures). The paper's world is 1.0.
friction: [0.6, 1.0]

# Payload mass, kg: from none to about a fifth of the rover's 45.8 kg (an instrument or sample
# payload of this rover class; assumed).
payload_kg: [0.0, 10.0]

# Payload's fore-aft position, m (+ forward): anywhere on the 0.736 m deck that keeps its 0.30 m
# box on it.
payload_x: [-0.2, 0.2]

# Run-up, front axle to the face at the start, m: the paper starts about 5 m away; 2 m still leaves
# about 2.9 s at 0.7 m/s to reach speed (under 0.5 s) and let the estimator and the scan settle.
approach: [2.0, 5.0]

# The face's yaw to the path, deg: a planner aiming square at a mapped face leaves a few degrees of
# heading and map error, and a natural ledge is never square. 10 deg is the paper's own yaw limit
# (its episodes end past |yaw| 10 deg). At 10 deg the left and right wheels meet the face 0.12 m
# (0.17 s) apart.
face_yaw_deg: [-10.0, 10.0]

# Rounding radius of the step's top edge, m: from a cut or cast sharp edge to a weathered or
# bullnosed one, up to a third of the wheel radius (assumed).
edge_radius: [0.0, 0.05]

# Multiplier on each link servo's P/I/D gains (each link drawn independently): a current-controlled
# servo's torque per command scales with its motor's torque constant, about +/-10 % unit to unit
# (a common datasheet tolerance, mem), and NdFeB magnets lose about 0.1 %/K over +/-40 K (+/-4 %).
servo_gain_scale: [0.85, 1.15]

# IMU mount misalignment, deg (pitch and roll each drawn): an uncalibrated mechanical mount is
# 0.5-2 deg off and about 0.1 deg remains after calibration (sensors.md, mem); consumer MEMS
# packages add about 1 deg of cross-axis error (MPU-9250 +/-2 %). The middle of the uncalibrated
# figure: a field rover whose IMU mount was not levelled.
imu_mount_deg: [-1.0, 1.0]

# Terrain families, in the order episodes cycle through them (their ranges: suspension/task/terrains.py).
terrains: [flat, step, drop, asymmetric-step, ditch, steps, slope, rough, rocks]
