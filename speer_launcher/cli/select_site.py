"""`speer select-site IMAGE --camera-info FILE [--json]`: the site selector on a saved image, offline.

The image must have been taken at the sensor head's survey pointing (config/sensor_head.yaml, or
--sensor-head). Without a rangefinder the range and position are predicted from the pit prior
(`range_measured: false`); the solver's envelope is checked unless --no-reachability.
Exit status: 0 a site, 1 no acceptable site (the reasons with their counts), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from speer_common.plan import InputError, PitGeometry


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("image", type=Path, help="image file (PNG, JPEG, ...) from the survey pointing")
    p.add_argument("--camera-info", type=Path, required=True,
                   help="CameraInfo as YAML/JSON (message fields width/height/k, or camera_info_manager format)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--scenario", default="test_pit_40m", help="scenario giving the pit prior, motor and gravity")
    p.add_argument("--pit", nargs=4, type=float, metavar=("LIP", "FAR_WALL", "WIDTH", "DEPTH"),
                   help="pit prior in metres instead of a scenario")
    p.add_argument("--sensor-head", type=Path, default=None, help="sensor head YAML (default config/sensor_head.yaml)")
    p.add_argument("--exclude", nargs=3, type=float, action="append", default=[], metavar=("X", "Y", "Z"),
                   help="launch-frame point of a site already used (repeatable)")
    p.add_argument("--exclusion-radius", type=float, default=3.0, help="m from every excluded site")
    p.add_argument("--no-reachability", action="store_true", help="skip the solver's envelope check")
    p.add_argument("--overlay", type=Path, default=None, help="write the overlay image here")
    p.add_argument("--max-sites", type=int, default=5)


def _site(c: Any) -> dict[str, Any]:
    return {"pixel": [c.u, c.v], "bearing": {"azimuth_rad": c.azimuth_rad, "elevation_rad": c.elevation_rad},
            "score": c.score, "position_m": [float(v) for v in c.point_m], "range_m": c.range_m,
            "range_measured": False, "slope_rad": c.slope_rad}


def run(args: argparse.Namespace) -> int:
    import cv2

    from speer_common.sensor_head import load_sensor_head
    from speer_launcher.sensing.camera_model import load_camera_info
    from speer_launcher.sensing.site_context import prior_from_scenario, solver_reachability
    from speer_launcher.sensing.site_selection import PitPrior, SelectionConfig, overlay, select

    def bad(msg: str) -> int:
        if args.json:
            print(json.dumps({"ok": False, "error": msg}))
        print(f"speer select-site: {msg}", file=sys.stderr)
        return 2

    try:
        k = load_camera_info(args.camera_info)
        head = load_sensor_head(args.sensor_head)
        if args.pit:
            lip, far, width, depth = args.pit
            prior = PitPrior(lip, far, width, depth)
            geometry, gravity, motor = PitGeometry(lip, depth, far), 1.62, "D12"
        else:
            prior, geometry, gravity, motor = prior_from_scenario(args.scenario)
        cfg = SelectionConfig(exclusion_radius_m=args.exclusion_radius, max_sites=max(1, args.max_sites))
        reach = None if args.no_reachability else solver_reachability(geometry, motor, gravity)
    except InputError as exc:
        return bad(str(exc))
    img = cv2.imread(str(args.image), cv2.IMREAD_UNCHANGED)
    if img is None:
        return bad(f"cannot read image {args.image}")
    try:
        sel = select(img, k, head, prior, cfg, [list(e) for e in args.exclude], reach)
    except InputError as exc:
        return bad(str(exc))
    if args.overlay is not None:
        cv2.imwrite(str(args.overlay), overlay(img, sel))
    out = {"ok": sel.ok, "reason": sel.reason, "site": _site(sel.sites[0]) if sel.sites else None,
           "alternatives": [_site(c) for c in sel.sites[1:]],
           "reject_counts": dict(sel.reject_counts.most_common())}
    if args.json:
        print(json.dumps(out, indent=2, allow_nan=False, default=lambda v: None if not math.isfinite(v) else v))
    elif sel.ok:
        c = sel.sites[0]
        x, y, z = c.point_m
        print(f"site at pixel ({c.u:.0f}, {c.v:.0f}), score {c.score:.2f}:"
              f" azimuth {math.degrees(c.azimuth_rad):.2f} deg, elevation {math.degrees(c.elevation_rad):.2f} deg,"
              f" predicted range {c.range_m:.2f} m,"
              f" at ({x:.2f}, {y:.2f}, {z:.2f}) m")
    else:
        print(sel.reason)
    return 0 if sel.ok else 1
