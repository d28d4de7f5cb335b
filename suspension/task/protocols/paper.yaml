# The paper's world: deterministic physics, the map's exact terrain, and only the IMU's noise
# changes with the episode seed. Nothing is drawn, so every world is the base scenario itself
# (its results and the committed regression baseline do not move).
name: paper
description: the paper's world (deterministic physics, exact terrain from the map, IMU noise per seed)
perception: ideal
