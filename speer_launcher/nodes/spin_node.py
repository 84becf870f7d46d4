"""`spin_node`: spin node. Placeholder until the actuation issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("spin wheels on the Maestro with Feedback 360 (actuation issue)")
