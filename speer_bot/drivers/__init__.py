"""The bot's device backends: IMU (LSM6DSOX), igniter, cameras; one folder per device driver."""
