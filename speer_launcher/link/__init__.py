"""The launcher's end of the ground link: `ground.GroundLink` (pure of rclpy; the node wraps it)."""
