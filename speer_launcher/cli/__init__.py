"""`speer` command line: one entry point, subcommands registered by the package that owns them.

Subcommands are imported lazily so `speer solve` does not pay for OpenCV or rclpy.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# name -> (module, help). Each module defines add_arguments(parser) and run(args) -> int.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "solve": ("speer_launcher.cli.solve", "solve a launch plan for one site"),
    "envelope": ("speer_launcher.cli.envelope", "deepest reachable floor for a motor"),
    "montecarlo": ("speer_sim.campaign.cli_montecarlo", "plan-and-fly Monte Carlo on a scenario"),
    "sim": ("speer_sim.campaign.cli_mission", "run a whole simulated mission and print its report"),
    "bot-replay": ("speer_bot.cli_replay", "run the bot's flight core on a recorded IMU log and a plan"),
}


def _load(name: str):  # type: ignore[no-untyped-def]
    return importlib.import_module(SUBCOMMANDS[name][0])


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="speer", description="SPEER flight software tools")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_module, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in SUBCOMMANDS:
        if argv and argv[0] not in ("-h", "--help"):
            parser.print_help(sys.stderr)
            print(f"speer: unknown command {argv[0]!r}", file=sys.stderr)
            return 2
        parser.print_help()
        return 0 if argv else 2
    name = argv[0]
    try:
        module = _load(name)
    except ModuleNotFoundError as exc:
        print(f"speer {name}: not built yet ({exc.name} is missing)", file=sys.stderr)
        return 3
    sub_parser = argparse.ArgumentParser(prog=f"speer {name}", description=SUBCOMMANDS[name][1])
    module.add_arguments(sub_parser)
    args = sub_parser.parse_args(argv[1:])
    return int(module.run(args))


if __name__ == "__main__":
    sys.exit(main())
