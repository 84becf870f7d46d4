# trajectory_solver node parameters (ROS 2 params file).
trajectory_solver:
  ros__parameters:
    model: finite                  # finite | impulsive | paper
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
    min_lip_clearance_m: 0.0       # bot surface over the lip
    lip_crossing_margin_m: 0.25    # (lip, depth) targets pass this far over the lip
    auto_min_lip_clearance_m: 0.5  # auto angle keeps this gap
    auto_spring_margin: 0.1        # auto angle leaves 10 % of spring travel and force unused (efficiency error, wear)
    min_turns_per_burn: 1.0        # spin floor: |omega| >= 2 pi n / burn time
    spin_direction: 1              # +1 / -1: sign of the spin about the mean-thrust axis
    max_touchdown_speed_mps: 0.5   # refuse plans predicted to land faster (m/s)
    stop_height_m: 0.0             # finite: rest this high above floor contact at burn end, then free fall (m)
    max_out_of_plane_m: 0.05       # refuse a site further than this off the launch plane (position.y or azimuth), m
