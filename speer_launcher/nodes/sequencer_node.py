"""`sequencer_node`: launch sequencer. Placeholder until the end-to-end-mission issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("the launch sequencer (end-to-end-mission issue)")
