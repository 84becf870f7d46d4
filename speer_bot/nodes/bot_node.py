"""`bot_node`: bot flight node. Placeholder until the bot issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("the bot's flight node (bot issue)")
