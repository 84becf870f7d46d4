"""`speer sim`: one whole simulated mission and its report (`make sim` runs it on the default scenario).

    bin/speer sim [--scenario NAME] [--seed N] [--json] [--out DIR] [--live] [-b NODE=BACKEND]

Prints the mission report (JSON with --json: outcome, touchdown_speed_mps, landing_error_m,
ignition_error_ms, exit_speed_error_mps, telemetry_complete, steps, reason, files, ...), writes
the trajectory/velocity plot, the site overlay and an MCAP recording of every topic to --out.
Exit status: 0 landed, 1 hard landing or abort, 2 refused or the mission could not run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

HELP = "run a whole simulated mission and print its report"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="test_pit_40m", help="scenario name in config/scenarios or a YAML path")
    p.add_argument("--seed", type=int, default=1, help="the world's noise seed")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--out", default="sim_out", help="directory for the report, plots, recording and logs")
    p.add_argument(
        "--time-scale", type=float, default=1.0,
        help="sim seconds per wall second (1: the launcher graph runs at its flight rates; faster starves a 2-core "
        "machine: the composed launcher alone needs ~0.45 core at 1x)",
    )
    p.add_argument("--live", action="store_true", help="serve the running mission to Foxglove (WebSocket)")
    p.add_argument("--live-port", type=int, default=8765)
    p.add_argument(
        "-b",
        "--backend",
        action="append",
        default=[],
        metavar="NODE=BACKEND",
        help="override a launcher node's backend (config/bringup.yaml)",
    )
    p.add_argument(
        "--world",
        action="append",
        default=[],
        metavar="PARAM=VALUE",
        help="a sim_world parameter, e.g. fault injection",
    )
    p.add_argument("--bot", action="append", default=[], metavar="PARAM=VALUE", help="a bot_node parameter")
    p.add_argument("--exclude-site", action="append", type=int, default=[], help="a site id used before")
    p.add_argument("--bots", type=int, default=1, help="a campaign: launch this many bots to distinct sites")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NODE.KEY=VALUE",
        help="a launcher node's parameter (config/bringup.yaml names), e.g. fault knobs",
    )
    p.add_argument("--timeout", type=float, default=600.0, help="wall seconds for the whole mission")
    p.add_argument("--abort-at", default="", metavar="STEP",
                   help="fault drill: the operator cancels the mission 1 s (sim) into this step")
    p.add_argument("--link-outage-at", default="", metavar="STEP",
                   help="fault drill: the bot link (through a relay) goes down both ways 1 s (sim) into this step")
    p.add_argument("--kill-launcher-at", default="", metavar="STEP",
                   help="fault drill: SIGKILL the composed launcher --drill-delay s (sim) into this step (spin_up: "
                   "and once the wheels turn), restart "
                   "it on the same world, read preflight, safe (detension, wheels stop, disarm), then fly the "
                   "mission again")
    p.add_argument("--descent-time-scale", type=float, default=None, metavar="S",
                   help="sim seconds per wall second from the arm to the touchdown (default --time-scale): the "
                   "sim's bot camera renders in wall time, so e.g. 0.2 gives a scout the frames "
                   "--bot flight_camera_hz=3.0 asks for (a double parameter takes a decimal point, as in ROS)")
    p.add_argument("--drill-delay", type=float, default=1.0, metavar="S",
                   help="sim seconds into its step a fault drill fires (default 1)")


def _pairs(items: list[str], what: str) -> dict[str, Any]:
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        k, sep, v = item.partition("=")
        if not sep or not k:
            raise ValueError(f"{what} {item!r} must be KEY=VALUE")
        out[k] = yaml.safe_load(v) if v else ""
    return out


def refused(args: argparse.Namespace, reason: str) -> int:
    rep: dict[str, Any] = {
        "outcome": "refused",
        "reason": reason,
        "touchdown_speed_mps": None,
        "landing_error_m": None,
        "ignition_error_ms": None,
        "exit_speed_error_mps": None,
        "telemetry_complete": False,
        "steps": [],
        "files": {},
    }
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        print(f"speer sim: refused: {reason}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from speer_common.errors import StartupError
    from speer_sim.campaign.mission_report import render_text
    from speer_sim.campaign.mission_runner import MissionError, MissionOptions, run_mission
    from speer_sim.world import scenario

    try:
        scenario.load(args.scenario)
    except scenario.ScenarioError as exc:
        return refused(args, f"scenario: {exc}")
    from speer_launcher.mission.sequence import STEPS

    for flag, step in (("--abort-at", args.abort_at), ("--link-outage-at", args.link_outage_at),
                       ("--kill-launcher-at", args.kill_launcher_at)):
        if step and step not in STEPS:
            return refused(args, f"{flag} {step!r} is not a mission step ({', '.join(STEPS)})")
    if not 0.0 <= args.drill_delay <= 120.0:
        return refused(args, f"--drill-delay {args.drill_delay} outside [0, 120] s")
    if args.descent_time_scale is not None and not 0.05 <= args.descent_time_scale <= 50.0:
        return refused(args, f"--descent-time-scale {args.descent_time_scale} outside [0.05, 50]")
    if not 0.05 <= args.time_scale <= 50.0:
        return refused(args, f"--time-scale {args.time_scale} outside [0.05, 50]")
    try:
        from speer_launcher.nodes.bringup import backend_overrides

        opts = MissionOptions(
            scenario=args.scenario,
            seed=args.seed,
            time_scale=args.time_scale,
            out_dir=Path(args.out),
            backends=backend_overrides(args.backend),
            world_params=_pairs(args.world, "--world"),
            bot_backends=_pairs(args.bot, "--bot"),
            live=args.live,
            live_port=args.live_port,
            exclude_site_ids=list(args.exclude_site),
            bots=args.bots,
            launcher_params={k: v for k, v in (item.split("=", 1) for item in args.param if "=" in item)},
            mission_timeout_s=args.timeout,
            abort_at=args.abort_at,
            link_outage_at=args.link_outage_at,
            launcher_kill_at=args.kill_launcher_at,
            abort_delay_s=args.drill_delay,
            descent_time_scale=args.descent_time_scale,
        )
        rep: dict[str, Any] = run_mission(opts)
    except (MissionError, StartupError, ValueError) as exc:
        return refused(args, str(exc))
    print(json.dumps(rep, indent=2, default=str) if args.json else render_text(rep))
    return {"landed": 0, "refused": 2}.get(rep["outcome"], 1)
