"""`preload_node`: preload node. Placeholder until the actuation issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("spring preload with the Tic stepper (actuation issue)")
