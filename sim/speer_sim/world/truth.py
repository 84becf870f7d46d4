"""The hardware as it really is: the simulated world's own bot and launcher, never the planner's.

Nominal hardware: config/bot.yaml (mass, radius) and config/launcher.yaml (spring, plate, stepper
drum, wheels, servo ranges), the files the planner also starts from. A scenario's `truth:` section
then overrides any of their fields, e.g. a calibrated spring efficiency or a bot heavier than its
config says:

    truth:
      bot: {mass_kg: 1.05}
      launcher: {spring_efficiency: 0.90}
      aim: {elevation_offset_deg: 0.5}   # the elevation servo's horn: the tube sits 0.5 deg high

The world flies this truth; a plan reaches it only as actuator commands (stepper target, elevation,
wheel speeds, loading attitude, ignition time), so a planner told the wrong mass or efficiency lands
hard here. Trade-study overrides (`speer montecarlo --set KEY=VALUE`) describe the hardware as built
and apply to the planner and to this truth alike (`with_launcher`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from speer_common.config_files import load_bot, load_launcher
from speer_common.paths import config_dir
from speer_common.plan import BotParams, InputError, LauncherParams
from speer_common.validation import FieldError, number
from speer_sim.dynamics.spring_launch import SpringParams, calibrate_losses

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Truth:
    bot: BotParams  # true mass (with the loaded motor) and radius
    launcher: LauncherParams  # true launcher mechanics
    elevation_offset_rad: float = 0.0  # the elevation servo's horn: the tube sits this far above the commanded

    def spring(self) -> SpringParams:
        """The stroke model's spring chain for this launcher, its friction and drag calibrated to the
        launcher's rated spring_efficiency with this bot (spring_launch.calibrate_losses)."""
        lp = self.launcher
        f_c, c_d, curve = calibrate_losses(
            lp.spring_constant_npm,
            lp.spring_mass_kg,
            lp.plate_mass_kg,
            self.bot.mass_kg,
            lp.max_compression_m,
            lp.spring_efficiency,
        )
        return SpringParams(lp.spring_constant_npm, lp.spring_mass_kg, lp.plate_mass_kg, f_c, c_d, curve)

    def compression_m(self, stepper_microsteps: FloatArray | float) -> FloatArray:
        """True spring compression a stepper target gives (the real cable drum, not the plan's),
        stopped at the spring's usable travel max_compression_m."""
        lp = self.launcher
        x = np.asarray(stepper_microsteps, dtype=float) / lp.stepper_microsteps_per_m
        return np.minimum(x, lp.max_compression_m)

    def with_launcher(self, overrides: Mapping[str, float]) -> Truth:
        """The launcher as built with these LauncherParams fields changed (InputError if impossible)."""
        return replace(self, launcher=replace(self.launcher, **dict(overrides))) if overrides else self


def nominal() -> Truth:
    """The hardware as config/bot.yaml and config/launcher.yaml describe it."""
    cfg = config_dir()  # at this call, so SPEER_CONFIG_DIR set after import still counts
    return Truth(load_bot(cfg / "bot.yaml"), load_launcher(cfg / "launcher.yaml"))


def from_mapping(data: Mapping[str, Any] | None, base: Truth | None = None) -> Truth:
    """`base` (default: nominal) with a scenario's `truth:` overrides; FieldError names the field (truth.*)."""
    t = base or nominal()
    data = dict(data or {})
    groups: dict[str, Any] = {"bot": t.bot, "launcher": t.launcher}
    aim = data.pop("aim", None) or {}
    for key in data:
        if key not in groups:
            raise FieldError(f"truth.{key}", "unknown section (allowed: bot, launcher, aim)")
    if not isinstance(aim, Mapping):
        raise FieldError("truth.aim", f"must be a mapping, got {type(aim).__name__}")
    offset = t.elevation_offset_rad
    for k, v in aim.items():
        if k != "elevation_offset_deg":
            raise FieldError(f"truth.aim.{k}", "unknown field (allowed: elevation_offset_deg)")
        deg = number(f"truth.aim.{k}", v)
        if not abs(deg) <= 10.0:
            raise FieldError(f"truth.aim.{k}", f"|{deg}| deg is beyond a servo horn's 10 deg")
        offset = math.radians(deg)
    out: dict[str, Any] = {}
    for key, current in groups.items():
        sec = data.get(key, {}) or {}
        if not isinstance(sec, Mapping):
            raise FieldError(f"truth.{key}", f"must be a mapping, got {type(sec).__name__}")
        known = {f.name for f in fields(current)}
        vals: dict[str, float] = {}
        for k, v in sec.items():
            if k not in known:
                raise FieldError(f"truth.{key}.{k}", f"unknown field (allowed: {', '.join(sorted(known))})")
            vals[k] = number(f"truth.{key}.{k}", v)
        try:
            out[key] = replace(current, **vals)
        except InputError as exc:
            raise FieldError(f"truth.{key}", str(exc)) from exc
    return Truth(out["bot"], out["launcher"], offset)
