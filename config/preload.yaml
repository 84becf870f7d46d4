# preload_node parameters (ROS 2 params file). Run in namespace /launcher.
preload:
  ros__parameters:
    backend: sim                    # sim | tic_serial
    port: /dev/ttyAMA1              # tic_serial: the Tic's TTL serial line (UNCONFIRMED wiring)
    baud: 9600                      # Tic factory default
    device: 14                      # Tic factory default device number (Pololu protocol)
    read_timeout_s: 0.1             # a Get Variable answer later than this is a timeout
    launcher_config: ""             # launcher YAML with the spring limits; empty = config/launcher.yaml
    control_rate_hz: 10.0           # status read + keepalive + checks; < 1000 ms command timeout
    max_speed_steps_s: 4000.0       # UNCONFIRMED: the Tic's max speed under the spring's load
    max_accel_steps_s2: 8000.0      # UNCONFIRMED
    backoff_speed_steps_s: 2000.0   # back-off (detension, abort) speed
    homing: limit_switch            # limit_switch | known_zero
    homing_timeout_s: 30.0
    default_timeout_s: 30.0         # a goal with timeout_s = 0 gets this
    tolerance_m: 0.0002             # success: |achieved - target| <= 0.2 mm
    encoder_microsteps_per_count: 1.0   # rotor encoder on the Tic (UNCONFIRMED: 0 if none fitted)
    max_following_error_m: 0.001    # count ahead of the encoder by more = stall
    device_grace_s: 0.5             # failed reads tolerated this long during motion
