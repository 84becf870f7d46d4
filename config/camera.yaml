# Raspberry Pi Camera v2 (IMX219) on the sensor head (HARDWARE.md). camera_node scales these
# intrinsics to its output resolution (width/height parameters); no distortion model yet
# (UNCONFIRMED: calibrate the real lens and write a camera_info file).
sensor_width_px: 3280
sensor_height_px: 2464
pixel_size_um: 1.12
focal_length_mm: 3.04
