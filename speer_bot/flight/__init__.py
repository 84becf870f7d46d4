"""The bot's flight core: the ignition state machine with its three inhibits, and the trim.

Pure (no rclpy, no wall time): driven by blocks of IMU samples and their timestamps
(core.FlightCore.step), and by commands the link layer has already authenticated."""
