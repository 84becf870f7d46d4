"""Spring preload: limits and goal checks (limits.py) and the controller state machine (controller.py)."""
