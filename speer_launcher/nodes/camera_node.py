"""`camera_node`: camera node. Placeholder until the sensing issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("Pi camera driver and its sim backend (sensing issue)")
