"""The launch sequence as a pure core: steps, timeouts, checks, abort to safe, outcome and report.

`sequence.Sequencer` walks the concept of operations against a `ports.MissionPorts` (the ROS
clients in sequencer_node, fakes in tests); nothing here imports rclpy.
"""
