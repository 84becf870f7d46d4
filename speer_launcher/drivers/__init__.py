"""Device drivers of the launcher, one folder per device (PX4 style): parser, backends."""
