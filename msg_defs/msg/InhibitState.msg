# The bot's three independent ignition inhibits (DESIGN.md). Ignition needs all three cleared.
bool armed                       # inhibit 1 cleared: armed by an authenticated command
bool launch_detected             # inhibit 2 cleared: spring acceleration pulse seen
bool free_fall_confirmed         # inhibit 3 cleared: free fall held for min_free_fall_s
float64 free_fall_duration_s     # s, current continuous free-fall time
float64 launch_pulse_peak_mps2   # m/s^2, peak specific force of the detected launch pulse
string last_safing_reason        # why the motor was last safed ("" = never)
