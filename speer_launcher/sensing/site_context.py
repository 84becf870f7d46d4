"""What the site selector knows besides the image: the pit as mapped (a scenario file's geometry
and width, or numbers), and the solver's verdict on a candidate (its reachable envelope).

Pure (no rclpy); shared by site_selector_node and `speer select-site`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from speer_common.config_files import load_bot, load_launcher, load_scenario_geometry, scenario_path
from speer_common.motor import load_motor
from speer_common.paths import config_dir
from speer_common.plan import InputError, LaunchSite, PitGeometry
from speer_launcher.flight_dynamics.solver import SolverConfig, solve
from speer_launcher.sensing.site_selection import PitPrior


def prior_from_scenario(name_or_path: str) -> tuple[PitPrior, PitGeometry, float, str]:
    """(prior, geometry, gravity, motor name) from a scenario YAML (geometry:, terrain.width_m)."""
    path = scenario_path(name_or_path, config_dir())
    geometry, data = load_scenario_geometry(path)
    try:
        width = float(data["terrain"]["width_m"])
        gravity = float(data.get("gravity_mps2", 1.62))
        motor = str(data.get("motor", "D12"))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"scenario {path}: terrain.width_m / gravity_mps2 / motor: {exc}") from None
    prior = PitPrior(geometry.lip_distance_m, geometry.far_wall_distance_m, width, geometry.floor_depth_m,
                     geometry.lip_height_m)
    return prior, geometry, gravity, motor


def solver_reachability(
    geometry: PitGeometry,
    motor: str = "D12",
    gravity_mps2: float = 1.62,
    launcher_config: str | Path | None = None,
    bot_config: str | Path | None = None,
    config: SolverConfig | None = None,
) -> Callable[[NDArray[np.float64]], str | None]:
    """reachable(point) for site_selection.select: None if the solver plans a feasible launch to
    the point once the rover has turned to it, else the solver's reason."""
    m = load_motor(motor, config_dir() / "motors")
    launcher = load_launcher(launcher_config or config_dir() / "launcher.yaml")
    bot = load_bot(bot_config or config_dir() / "bot.yaml")

    def reachable(point: NDArray[np.float64]) -> str | None:
        site = LaunchSite(math.hypot(float(point[0]), float(point[1])), float(point[2]))
        try:
            sol = solve(site, geometry, m, gravity_mps2=gravity_mps2, bot=bot, launcher=launcher, config=config)
        except InputError as exc:
            return str(exc)
        return None if sol.feasible else sol.reason

    return reachable
