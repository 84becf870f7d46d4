"""Spin-up of the bot in the launcher's two wheels: the servo's pulse map, the inner PI loop per
wheel and the spin-up state machine the spin node runs (pure cores, no rclpy)."""
