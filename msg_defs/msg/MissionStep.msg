# One step of the launch sequence as the sequencer ran it.
string name                      # select_site, measure_range, solve, upload_plan, aim, preload, calibrate_gyro,
                                 # spin_up, arm, release, measure_exit_speed, uplink_trim, track
string status                    # "ok", "failed", "skipped", "open_loop" (post-release degradation)
float64 started_s                # s, node clock at the step's start
float64 duration_s               # s, node clock
string detail                    # what it did, or why it failed
