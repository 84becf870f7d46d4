"""`rangefinder_node`: SF11 rangefinder node. Placeholder until the sensing issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("LightWare SF11 rangefinder driver and its sim backend (sensing issue)")
