"""`aim_node`: aim node. Placeholder until the actuation issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("elevation and latch servos on the Maestro (actuation issue)")
