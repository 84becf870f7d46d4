# The launcher graph (bringup): every launcher node, its class (composed mode) and executable
# (separate processes), its backend and its parameters file (in config/). Override a backend per
# node on the command line: `bringup -b rangefinder=sf11_serial`. All nodes run in namespace
# /launcher; sim backends talk to sim_world (/sim/...), real ones to the devices.
namespace: launcher
# composed: events (rclpy's EventsExecutor, its queue in C++; the coroutines the callbacks await
# are stepped by the spin loop: speer_common/composed_executor.py) or threads (rclpy's
# MultiThreadedExecutor of executor_threads, which rebuilds its wait set in Python per callback)
executor: events
executor_threads: 8          # threads only
nodes:
  rangefinder:
    class: speer_launcher.nodes.rangefinder_node:RangefinderNode
    executable: rangefinder_node
    backend: sim             # sim | sf11_serial (port, baud)
  camera:
    class: speer_launcher.nodes.camera_node:CameraNode
    executable: camera_node
    backend: sim             # sim | v4l2
  site_selector:
    class: speer_launcher.nodes.site_selector_node:SiteSelectorNode
    executable: site_selector_node
  trajectory_solver:
    class: speer_launcher.nodes.trajectory_solver_node:TrajectorySolverNode
    executable: trajectory_solver_node
    params_file: solver.yaml
  aim:
    class: speer_launcher.nodes.aim_node:AimNode
    executable: aim_node
    backend: sim             # sim | maestro_serial
  preload:
    class: speer_launcher.nodes.preload_node:PreloadNode
    executable: preload_node
    backend: sim             # sim | tic_serial
  spin:
    class: speer_launcher.nodes.spin_node:SpinNode
    executable: spin_node
    backend: sim             # sim | maestro_serial
  exit_speed:
    class: speer_launcher.nodes.exit_speed_node:ExitSpeedNode
    executable: exit_speed_node
    backend: sim             # sim | gpiod
  ground_link:
    class: speer_launcher.nodes.ground_link_node:GroundLinkNode
    executable: ground_link_node
  sequencer:
    class: speer_launcher.nodes.sequencer_node:SequencerNode
    executable: sequencer_node
    params_file: sequencer.yaml
