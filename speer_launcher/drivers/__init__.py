"""Device drivers, one folder per device (PX4 style): byte protocol, backends, their fixtures."""
