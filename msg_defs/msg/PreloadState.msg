# Spring preload (stepper via cable) state (`preload` node, topic `preload_state`).
uint8 STATE_IDLE=0
uint8 STATE_LOADING=1
uint8 STATE_HOLDING=2
uint8 STATE_RELEASING=3
uint8 STATE_FAULT=4
uint8 STATE_HOMING=5
std_msgs/Header header
uint8 state                      # STATE_* above
bool homed                       # the Tic's position is certain (homed, or adopted at start)
float64 compression_m            # m, current spring compression (encoder when fitted, else the Tic's count)
float64 target_compression_m     # m, commanded compression
float64 spring_force_n           # N, k * compression
int32 stepper_position           # microsteps, Tic current position
int32 stepper_target             # microsteps, Tic target position
bool position_uncertain          # Tic misc flag bit 1: position must not be trusted
uint16 error_status              # Tic error status bits (see HARDWARE.md)
string message                   # what the node is doing, or why it stopped
