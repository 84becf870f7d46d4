# The paper's example (lip 5 m away there; here the rover parks at the lip, 1.2 m), floor 80 m down (Haruyama's first depth estimate).
# With the real D12 (16.84 N*s) this is out of reach (DESIGN.md "Feasibility").
name: paper_80m
description: The SPEER paper's example pit, lip 1.2 m from the tube exit (the rover parked at the lip), floor 80 m down, 65 m across.
gravity_mps2: 1.62
motor: D12
geometry:
  lip_distance_m: 1.2
  floor_depth_m: 80.0
  far_wall_distance_m: 66.2
  lip_height_m: 0.0
  overhang_m: 0.0
target: {x_m: 19.2, y_m: 0.0}
terrain:
  width_m: 65.0
  resolution_m: 0.1
  roughness_m: 0.2
  seed: 80
  boulders: {count: 120, radius_min_m: 0.2, radius_max_m: 1.5, clear_radius_m: 4.0}
sun: {azimuth_deg: 20.0, elevation_deg: 40.0}
noise:
  spring_efficiency_rel: 0.03
  range_m: 0.1
  elevation_deg: 0.2
  release_timing_s: 0.005
  wheel_slip_rel: 0.02
# rover parked at the lip, sensor mast 0.3 m behind it (config/sensor_head.yaml); the lip was 5 m out before
launcher_pose: {exit_height_m: 0.5}
# The hardware the world flies: config/bot.yaml + config/launcher.yaml with any field overridden
# here, e.g. {bot: {mass_kg: 1.05}, launcher: {spring_efficiency: 0.90}} (speer_sim/truth.py).
truth: {}
