# Mare Tranquillitatis pit (LRO NAC): 100 x 86 m across, floor to 105 m down, a floor reaching at
# least 25 m under an overhanging rim.
name: mare_tranquillitatis
description: Mare Tranquillitatis pit, 100 x 86 m, floor 100-105 m down, 25 m overhang.
gravity_mps2: 1.62
motor: D12
geometry:
  lip_distance_m: 1.2
  floor_depth_m: 100.0
  far_wall_distance_m: 101.2
  lip_height_m: 0.0
  overhang_m: 25.0
target: {x_m: 26.2, y_m: 0.0}
terrain:
  width_m: 86.0
  resolution_m: 0.1
  roughness_m: 0.3
  floor_tilt_m: 5.0
  roof_thickness_m: 8.0
  seed: 105
  boulders: {count: 200, radius_min_m: 0.2, radius_max_m: 2.5, clear_radius_m: 5.0}
sun: {azimuth_deg: 10.0, elevation_deg: 25.0}
noise: {}
# rover parked at the lip, sensor mast 0.3 m behind it (config/sensor_head.yaml); the lip was 5 m out before
launcher_pose: {exit_height_m: 0.5}
# The hardware the world flies: config/bot.yaml + config/launcher.yaml with any field overridden
# here, e.g. {bot: {mass_kg: 1.05}, launcher: {spring_efficiency: 0.90}} (speer_sim/truth.py).
truth: {}
