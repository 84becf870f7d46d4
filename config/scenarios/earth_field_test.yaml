# The paper's next step: a prototype drop in Arizona. A 25 m drop off a basalt lip on the Coconino
# Plateau near Flagstaff, AZ (site elevation 2100 m; Flagstaff 2106 m), on a 20 C morning, in a light
# breeze. What is feasible on Earth (bin/speer envelope --motors all --body earth; measured with this
# tree's solver, in vacuum and in this air): from the rover parked at the lip a 1 kg bot needs the
# Estes E16 (33.6 N*s, 82 g loaded). For a 1 kg bot at this site (vacuum solve, auto angle) the D12
# needs 32.6 N*s (it lands only a 0.5 kg bot), the E12 38.4 N*s of its 27.1, the E15W 42.5 of 39.7, the
# E18W 39.7 of 38.2 (their long burns spend impulse against gravity); the F15 and F24W need more
# stroke than the spring has (12.8 and 11.0 cm > 10 cm).
name: earth_field_test
description: >-
  Earth field test near Flagstaff, Arizona (2100 m, 20 C, 3 m/s breeze with 0.5 m/s gusts): lip 1.2 m from
  the launcher, floor 25 m down, 20 m across. Bot 1.0 kg as launched (config/bot.yaml) with an Estes E16
  (33.6 N*s), the lightest library motor whose plan is feasible for a 1 kg bot here.
body: earth
gravity_mps2: 9.81
atmosphere: isa
site_elevation_m: 2100.0
temperature_c: 20.0
wind: {speed_mps: 3.0, toward_deg: 90.0, gust_sigma_mps: 0.5, gust_tau_s: 5.0}
motor: E16
geometry:
  lip_distance_m: 1.2
  floor_depth_m: 25.0
  far_wall_distance_m: 21.2
  lip_height_m: 0.0
  overhang_m: 0.0
target:            # nominal landing site on the floor (launch frame)
  x_m: 7.0
  y_m: 0.0
terrain:
  width_m: 20.0
  resolution_m: 0.1
  roughness_m: 0.1
  roughness_wavelength_m: 4.0
  floor_tilt_m: 0.0
  ridge_width_m: 2.0
  roof_thickness_m: 4.0
  seed: 25
  boulders: {count: 20, radius_min_m: 0.2, radius_max_m: 0.8, clear_radius_m: 3.0}
sun: {azimuth_deg: 20.0, elevation_deg: 70.0}  # June late morning at 35 N: the sun SE at 70 deg, the rover on the pit's NW rim
# launching toward it (azimuth from the launch direction): the near wall's shadow falls behind the lip and the
# floor a budgeted E16 plan reaches (x <= ~11 m) is lit; launched away from the sun the 25 m near wall shades the
# floor out to ~10 m (25 / tan 70 deg) and every lit site is beyond the spring's reach with the stop margin
noise:             # 1 sigma; the hardware floors unless raised (see test_pit_40m.yaml)
  spring_efficiency_rel: 0.03
  range_m: 0.1
  elevation_deg: 0.2
  release_timing_s: 0.005
  wheel_slip_rel: 0.02
  launch_angle_deg: 0.1
  drag_cd_rel: 0.10  # the bot's Cd about the smooth-sphere mean (speer_sim/world/noise.py)
launcher_pose: {exit_height_m: 0.5, azimuth_deg: 0.0}
truth: {}
bot_timing: {odr_hz: 1660.0, launch_threshold_mps2: 50.0, exit_threshold_mps2: 10.0}
