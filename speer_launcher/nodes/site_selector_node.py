"""`site_selector_node`: site selector. Placeholder until the sensing issue delivers it."""

from speer_common.node_main import not_built


def main() -> int:
    return not_built("landing-site selection from image and range (sensing issue)")
