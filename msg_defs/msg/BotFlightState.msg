# The bot's flight state machine (speer_bot flight node).
uint8 STATE_SAFE=0
uint8 STATE_PLAN_LOADED=1
uint8 STATE_ARMED=2
uint8 STATE_LAUNCHED=3
uint8 STATE_COAST=4
uint8 STATE_BURN=5
uint8 STATE_LANDED=6
uint8 STATE_SCIENCE=7
uint8 STATE_ABORT=8
uint8 STATE_SAFED=9
std_msgs/Header header
uint8 state                      # STATE_* above
uint32 plan_id                   # plan in force (0 = none)
InhibitState inhibits
float64 time_since_launch_s      # s since separation as the bot detects it (its IMU's tube exit; NaN before)
float64 measured_launch_speed_mps  # m/s, integrated from the launch pulse (NaN before launch)
float64 ignition_time_s          # s after separation, corrected ignition time in force
float64 spin_rate_radps          # rad/s, |gyro| magnitude
string transition_reason           # why the bot entered this state, in its words ("" before any transition)
