# The launch speed measured as the bot left the tube (speer_common/exit_speed/: light_gate, bot_imu).
# Topic /launcher/exit_speed. A refused reading (valid false) says why; the plan then flies open loop.
std_msgs/Header header              # stamp = separation (the bot leaving the tube) on the launcher clock
string source                       # "light_gate" | "bot_imu"
bool valid                          # false: `reason` says why the reading was refused
string reason                       # empty when valid
float64 speed_mps                   # m/s along the tube at separation (NaN when not valid)
float64 sigma_mps                   # m/s, 1-sigma uncertainty of speed_mps
