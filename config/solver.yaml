# trajectory_solver node parameters (ROS 2 params file).
# The solver's tuning (model, min_lip_clearance_m, lip_crossing_margin_m, auto_min_lip_clearance_m,
# auto_spring_margin, min_turns_per_burn, spin_direction, max_touchdown_speed_mps, stop_height_m)
# has its defaults in one place, SolverConfig (speer_launcher/flight_dynamics/config.py), which the
# node's parameters and `speer solve` both read; add a key here only to override it, e.g.
#     stop_height_m: 0.2           # finite: rest this high above floor contact at burn end (m)
trajectory_solver:
  ros__parameters:
    motor: D12                     # name in config/motors/ or a path to a .eng file
    gravity_mps2: 1.62             # Moon (paper: 1.62 in the text, 1.625 in its notation table)
    auto_angle: true               # landing_site previews: the solver picks the angle (`solve` requests carry their own)
    launch_angle_rad: 0.7854       # landing_site previews when auto_angle is false (45 deg); within the launcher's min/max
    scenario: ""                   # name in config/scenarios/ or a path to a scenario YAML; its geometry: is the pit
    launcher_config: ""            # launcher YAML (LauncherParams); empty = config/launcher.yaml
    bot_config: ""                 # bot YAML (BotParams); empty = config/bot.yaml
    lip_distance_m: 5.0            # used when no scenario is given (paper's d)
    floor_depth_m: 40.0
    far_wall_distance_m: 70.0
    max_out_of_plane_m: 0.05       # refuse a site further than this off the launch plane (position.y or azimuth), m
