"""`sim_world_node`: sim world node. Placeholder until the simulator issue delivers it."""

from speer_launcher.common.node_main import not_built


def main() -> int:
    return not_built("the simulated world (simulator issue)")
