"""`speer envelope`: the deepest floor a motor can soft-land on (impulse limit)."""

from __future__ import annotations

import argparse
import json
import math
import sys

from speer_common.config_files import load_bot, load_launcher
from speer_common.motor import load_motor
from speer_common.plan import InputError
from speer_launcher.cli.solve import add_common, allow_negative_numbers, parse_angle
from speer_launcher.flight_dynamics.envelope import max_depth
from speer_launcher.flight_dynamics.solver import SolverConfig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    allow_negative_numbers(parser)
    parser.add_argument("--lip-distance", type=float, default=5.0, help="near lip distance d (m, default 5)")
    add_common(parser, angle_default="45, the paper's figure")
    parser.set_defaults(angle="45")


def run(args: argparse.Namespace) -> int:
    try:
        env = max_depth(
            load_motor(args.motor),
            gravity_mps2=args.gravity,
            lip_distance_m=args.lip_distance,
            angle_rad=parse_angle(args.angle),
            bot=load_bot(args.bot_config),
            launcher=load_launcher(args.launcher_config),
            config=SolverConfig(model=args.model),
        )
    except InputError as exc:
        print(f"speer envelope: {exc}", file=sys.stderr)
        return 2
    out = {
        "max_depth_m": env.max_depth_m,
        "motor": env.motor,
        "model": env.model,
        "impulse_available_ns": env.impulse_available_ns,
        "gravity_mps2": env.gravity_mps2,
        "lip_distance_m": env.lip_distance_m,
        "launch_angle_deg": math.degrees(env.launch_angle_rad),
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        w = max(len(k) for k in out)
        print("\n".join(f"{k:<{w}}  {v:.3f}" if isinstance(v, float) else f"{k:<{w}}  {v}" for k, v in out.items()))
    return 0
