# A bounded correction of the bot's ignition time, computed by the launcher from the exit speed it
# measured (speer_launcher/flight_dynamics/retime.py) and uplinked during the coast (authenticated by
# the ground link, SendTrim). The bot accepts it only through speer_common/trim.py:check_trim
# (bounded, before its deadline, not in the past); refused or missing, it flies its uplinked plan.
uint32 plan_id                      # the IgnitionPlan.plan_id this trim corrects
uint64 counter                      # monotonically increasing per plan (replay protection)
float64 ignition_time_s             # s since separation (the bot leaving the tube): the new ignition time
float64 trim_s                      # s, new - planned ignition_time_s (bounded, TrimPolicy.max_abs_trim_s)
float64 sigma_s                     # s, 1-sigma uncertainty of ignition_time_s from the exit-speed measurement
builtin_interfaces/Time stamp       # when the launcher computed it (launcher clock)
