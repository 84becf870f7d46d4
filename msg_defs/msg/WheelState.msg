# Spin wheel state (`spin` node). Index 0: spin wheel (about b_z), index 1: precession wheel.
std_msgs/Header header
float64[2] speed_radps           # rad/s, measured wheel speeds (Feedback 360, differentiated angle)
float64[2] target_radps          # rad/s, commanded wheel speeds
float64[2] angle_rad             # rad, measured shaft angles in [0, 2 pi)
bool at_target                   # both wheels within tolerance of the target
bool feedback_valid              # false: feedback lost or implausible; speeds not to be trusted
