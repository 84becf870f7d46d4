# SPEER launcher mechanics (LauncherParams). SI units, angles in radians.
spring_constant_npm: 4012.0        # PC105 spring, paper Table "Mass breakdown" / HARDWARE.md
spring_mass_kg: 0.030              # UNCONFIRMED: not in the BOM; weigh the spring (a third of it moves)
plate_mass_kg: 0.037               # pusher plate 17 g + steel frame 20 g (paper BOM, HARDWARE.md)
spring_efficiency: 0.92            # UNCONFIRMED: fit from bench launches (spring.fit_spring_efficiency)
max_compression_m: 0.10            # UNCONFIRMED: PC105 usable travel, measure on the launcher
max_spring_force_n: 400.0          # UNCONFIRMED: stepper/cable limit (paper's case needs k x = 180 N)
stepper_microsteps_per_m: 80000.0  # UNCONFIRMED: STP-MTRH step angle x microstepping / cable drum
wheel_radius_m: 0.01325            # JSumo silicone wheel (paper BOM)
wheel_max_speed_radps: 12.566      # Parallax Feedback 360: ~120 RPM under feedback (HARDWARE.md)
min_launch_angle_rad: 0.17453      # 10 deg, UNCONFIRMED elevation-servo range
max_launch_angle_rad: 1.39626      # 80 deg, UNCONFIRMED elevation-servo range
max_cone_angle_rad: 1.30900        # 75 deg: beyond it the wheels' w1 dominates and the mean thrust is tiny
