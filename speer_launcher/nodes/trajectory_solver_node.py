"""`trajectory_solver_node`: trajectory solver node. Placeholder until the solver issue delivers it."""

from speer_launcher.common.node_main import not_built


def main() -> int:
    return not_built("the trajectory solver (solver issue)")
