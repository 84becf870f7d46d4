# Sensor head: a pan-tilt unit at the top of a short mast beside the launch tube, carrying the Pi
# Camera v2 and the LightWare SF11/C (speer_common/sensor_head.py gives the frames).
# Launch frame: origin at the tube exit, x toward the pit, y left, z up. SI units, angles in rad.
# The rover parks with the mast 0.3 m behind the lip (scenarios: lip 1.2 m from the tube exit); the
# mast stands 0.35 m left of the tube so the bot's trajectory never meets it.
position_m: [0.9, 0.35, 2.0]          # pan-tilt centre: 0.9 m forward, 0.35 m left, 2.0 m above the tube exit
survey_pan_rad: 0.0                   # camera pointing while imaging the pit
survey_tilt_rad: -1.13446             # -65 deg: the floor from the lip to the far wall in the 48.8 deg VFOV
pan_limits_rad: [-1.5708, 1.5708]     # UNCONFIRMED: pan-tilt unit range (+-90 deg)
tilt_limits_rad: [-1.5708, 0.34907]   # UNCONFIRMED: -90..+20 deg
pointing_sigma_rad: 0.0034907         # 0.2 deg, 1-sigma of the pan/tilt encoders (the Monte Carlo's elevation noise)
rangefinder_offset_m: [0.0, 0.0, 0.0] # SF11 optical origin at the pan-tilt centre (head frame: x boresight, y left, z up)
rangefinder_alignment_rad: [0.0, 0.0] # UNCONFIRMED: (yaw, pitch) of the beam off the head boresight; calibrate on the spot in the image
camera_offset_m: [0.0, 0.0, 0.06]     # camera 6 cm above the SF11 on the head
camera_alignment_rad: [0.0, 0.0, 0.0] # UNCONFIRMED: (yaw, pitch, roll) of the optical axis off the head boresight
