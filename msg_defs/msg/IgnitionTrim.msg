# An ignition trim for the bot (contract in TEAM.md; owner "loop"). Times count from separation.
uint32 plan_id                   # the plan this trim refers to
uint64 counter                   # monotonically increasing per trim
float64 ignition_time_s          # s from separation: the new ignition time
float64 trim_s                   # s, new - planned ignition time
float64 sigma_s                  # s, 1-sigma uncertainty of the new ignition time
builtin_interfaces/Time stamp    # when the trim was computed (launcher clock)
