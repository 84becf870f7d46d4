# Elevation servo and latch state of the launcher (`aim` node).
std_msgs/Header header
float64 elevation_rad            # rad, measured/commanded launch elevation above the horizon
float64 target_elevation_rad     # rad, commanded elevation
bool at_target                   # elevation within tolerance of the target
bool latch_closed                # true: the bot is held; false: released
float64 latch_servo_pulse_s      # s, commanded latch servo pulse width (0 = pulses off)
float64 elevation_servo_pulse_s  # s, commanded elevation servo pulse width (0 = none commanded yet)
