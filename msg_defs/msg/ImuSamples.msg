# The bot's TRUE (noise-free) IMU, every sample of one sim_world tick (sim_world -> the bot's sim IMU
# backend, which adds the LSM6DSOX's noise, bias, clipping and quantization: speer_sim/sensors/imu_model.py).
# Samples fall on the world's IMU grid t = k * period_s (sim time); a tick carries every k with
# t in (previous tick, this tick]. Covers the whole mission: spinning in the wheels (gravity reaction,
# wheel spin with slip), the spring pulse in the tube, free fall, the burn, rest after touchdown.
std_msgs/Header header           # stamp = sim time of the first sample (t_s[0]); frame_id "bot" (body axes)
uint64 first_index               # k of the first sample (consecutive messages continue k: gaps = lost messages)
float64 period_s                 # s, 1 / output data rate
float64[] t_s                    # s, sim time of each sample (the /clock time base)
float64[] ax                     # m/s^2, specific force along body x (acceleration minus gravity)
float64[] ay                     # m/s^2, specific force along body y
float64[] az                     # m/s^2, specific force along body z (the thrust axis)
float64[] gx                     # rad/s, angular velocity about body x
float64[] gy                     # rad/s, angular velocity about body y
float64[] gz                     # rad/s, angular velocity about body z
