"""`ground_link_node`: ground link. Placeholder until the bot issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("the LTE ground link to the bot (bot issue)")
