# aim node parameters (ROS 2 params file): elevation, sensor-head tilt and latch servos on the Maestro.
aim:
  ros__parameters:
    backend: sim                   # sim | maestro_serial
    port: ""                       # maestro_serial: e.g. /dev/ttyAMA0 (shared with the spin node when composed)
    baud: 115200
    device: 12
    elevation_channel: 2
    latch_channel: 3
    tilt_enabled: false            # true when the sensor head (sensing issue) has a tilt servo
    tilt_channel: 4
    # Calibration tables, measured on the launcher (UNCONFIRMED placeholders until then):
    # angle (rad) -> pulse (s), strictly increasing angles, interpolated linearly, refused outside.
    elevation_cal_angle_rad: [0.17453, 0.7854, 1.39626]
    elevation_cal_pulse_s: [0.00105, 0.0015, 0.00195]
    tilt_cal_angle_rad: [0.0, 0.7854, 1.5708]       # tilt below the horizon
    tilt_cal_pulse_s: [0.001, 0.0015, 0.002]
    latch_closed_pulse_s: 0.0011
    latch_open_pulse_s: 0.0019
    elevation_speed_radps: 0.5     # slow: the tube carries the loaded spring
    tilt_speed_radps: 1.0
    settle_margin_s: 0.3
    preload_tolerance_m: 0.0005    # release checks against the committed plan
    wheel_tolerance_rel: 0.10
    elevation_tolerance_rad: 0.0034907   # 0.2 deg
    max_state_age_s: 1.0
    solution_topic: solution       # trajectory_solver's latched committed plan (/launcher/solution)
    preload_state_topic: preload_state
    wheel_state_topic: wheel_state
