"""LSM6DSOX 6-axis IMU on I2C (smbus2): register map, FIFO word parser, driver."""
