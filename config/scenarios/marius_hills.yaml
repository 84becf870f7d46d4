# Marius Hills hole (Haruyama et al. 2009): about 65 m across, 80-88 m deep.
name: marius_hills
description: Marius Hills hole, 65 m across, floor 80 m (near side) to 88 m (far side) down.
gravity_mps2: 1.62
motor: D12
geometry:
  lip_distance_m: 1.2
  floor_depth_m: 80.0
  far_wall_distance_m: 66.2
  lip_height_m: 0.0
  overhang_m: 0.0
target: {x_m: 21.2, y_m: 0.0}
terrain:
  width_m: 65.0
  resolution_m: 0.1
  roughness_m: 0.3
  floor_tilt_m: 8.0
  seed: 65
  boulders: {count: 150, radius_min_m: 0.2, radius_max_m: 2.0, clear_radius_m: 4.0}
sun: {azimuth_deg: -40.0, elevation_deg: 30.0}
noise: {}
# rover parked at the lip, sensor mast 0.3 m behind it (config/sensor_head.yaml); the lip was 5 m out before
launcher_pose: {exit_height_m: 0.5}
# The hardware the world flies: config/bot.yaml + config/launcher.yaml with any field overridden
# here, e.g. {bot: {mass_kg: 1.05}, launcher: {spring_efficiency: 0.90}} (speer_sim/truth.py).
truth: {}
