"""Parallax Feedback 360 shaft-angle feedback: the 910 Hz PWM's duty cycle decoded to angle
(decode.py) and read as GPIO edge events (gpiod_reader.py)."""
