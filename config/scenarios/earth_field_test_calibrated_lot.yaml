# earth_field_test flown with a motor lot calibrated by its own static fires (bin/speer calibrate motor) to
# 1 % impulse, 1 % burn time, 1 % shape and 2 ms igniter spread (config/motor_lot_calibrated_target.yaml:
# targets for a calibration, not a measured lot), planned with the robust stop (`trajectory_solver`
# parameter robust_stop: true; `bin/speer montecarlo --robust-stop`). The configuration README "Earth and
# Mars" recommends for the Arizona prototype, with what it lands and why: the same site, bot and motor as
# earth_field_test, only the lot's scatter cut.
name: earth_field_test_calibrated_lot
description: >-
  Earth field test near Flagstaff, Arizona (2100 m, 20 C, 3 m/s breeze with 0.5 m/s gusts): lip 1.2 m from
  the launcher, floor 25 m down, 20 m across. Bot 1.0 kg as launched (config/bot.yaml) with an Estes E16
  (33.6 N*s) from a lot calibrated by its static fires (1 % impulse and burn time, 2 ms igniter spread).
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
  # the calibrated lot (config/motor_lot_calibrated_target.yaml); the igniter's mean delay stays the lot's
  motor_impulse_rel: 0.01
  motor_burn_time_rel: 0.01
  motor_shape_rel: 0.01
  igniter_delay_sigma_s: 0.002
launcher_pose: {exit_height_m: 0.5, azimuth_deg: 0.0}
truth: {}
bot_timing: {odr_hz: 1660.0, launch_threshold_mps2: 50.0, exit_threshold_mps2: 10.0}
