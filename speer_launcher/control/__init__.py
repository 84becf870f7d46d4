"""Launcher control cores (pure: no rclpy, time passed in)."""
