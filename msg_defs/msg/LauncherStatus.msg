# Launch sequencer status (`sequencer` node), published at a fixed rate and on every change.
uint8 PHASE_IDLE=0
uint8 PHASE_SITE_SELECTED=1
uint8 PHASE_SOLVED=2
uint8 PHASE_PLAN_UPLOADED=3
uint8 PHASE_PRELOADING=4
uint8 PHASE_SPINNING=5
uint8 PHASE_READY=6
uint8 PHASE_LAUNCHED=7
uint8 PHASE_ABORTING=8
uint8 PHASE_SAFE=9
std_msgs/Header header
uint8 phase                      # PHASE_* above
string detail                    # why the sequencer is in this phase (abort reason, wait cause)
uint32 site_id                   # site the current plan targets (0 = none)
float64 solution_age_s           # s, age of the plan in use (inf = none)
float64 range_age_s              # s, age of the latest rangefinder reading (inf = none)
bool bot_armed                   # bot reported ARMED with all ground-side inhibits as expected
uint32 launches                  # bots launched since start
uint32 aborts                    # aborts since start
