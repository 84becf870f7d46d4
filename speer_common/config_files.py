"""Read the plain YAML parameter files (config/launcher.yaml, bot.yaml, scenarios) into the
frozen dataclasses, so bad files fail as InputError naming the file and the key.

The hardware files (launcher, bot) must give every key: they are the planner's model and the
simulator's truth, so a field silently left at the dataclass default is a hazard."""

from __future__ import annotations

from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, TypeVar

import yaml

from speer_common.paths import config_dir
from speer_common.plan import BotParams, InputError, LauncherParams, PitGeometry
from speer_common.validation import number

T = TypeVar("T")
_config_dir = config_dir  # scenario_path's parameter shadows the name


def __getattr__(name: str) -> Path:
    """CONFIG_DIR, for old callers: config_dir() when read, not at import."""
    if name == "CONFIG_DIR":
        return config_dir()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def read_yaml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"config file not found: {p}") from None
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"config file {p} unreadable: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(f"config file {p}: expected a mapping at the top level")
    return data


def _build(cls: type[T], data: Any, where: str, *, require_all: bool = False) -> T:
    """cls from a YAML mapping; require_all: every field must be given (no dataclass default)."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a mapping")
    known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - known, key=str)
    if unknown:
        raise InputError(
            f"{where}: unknown key(s) {', '.join(map(str, unknown))} (known: {', '.join(sorted(known))})"
        )
    values = {k: number(str(k), v, strings=True, source=where) for k, v in data.items()}  # YAML 1.1: 1e-3 is a str
    missing = sorted(
        f.name
        for f in fields(cls)  # type: ignore[arg-type]
        if f.name not in values and (require_all or (f.default is MISSING and f.default_factory is MISSING))
    )
    if missing:
        raise InputError(f"{where}: missing key(s) {', '.join(missing)}")
    try:
        return cls(**values)
    except ValueError as exc:  # InputError from the dataclass's own checks: it names the field
        raise InputError(f"{where}: {exc}") from None


def load_launcher(path: str | Path | None = None) -> LauncherParams:
    """A launcher YAML; None: <config dir>/launcher.yaml, looked up now."""
    path = config_dir() / "launcher.yaml" if path is None else path
    return _build(LauncherParams, read_yaml(path), str(path), require_all=True)


def load_bot(path: str | Path | None = None) -> BotParams:
    """A bot YAML; None: <config dir>/bot.yaml, looked up now."""
    path = config_dir() / "bot.yaml" if path is None else path
    return _build(BotParams, read_yaml(path), str(path), require_all=True)


def scenario_path(name_or_path: str | Path, config_dir: str | Path | None = None) -> Path:
    """A scenario YAML: an existing path, else `<config_dir>/scenarios/<name>.yaml` (config_dir
    None: the config dir, looked up now)."""
    spec = str(name_or_path).strip()
    if not spec:
        raise InputError("scenario: empty name")
    p = Path(spec)
    if p.is_file() or "/" in spec:
        return p
    base = _config_dir() if config_dir is None else Path(config_dir)
    return base / "scenarios" / (spec if p.suffix in (".yaml", ".yml") else f"{spec}.yaml")


def load_scenario_geometry(path: str | Path) -> tuple[PitGeometry, dict[str, Any]]:
    """(geometry, whole scenario mapping) from a scenario YAML's `geometry:` section."""
    data = read_yaml(path)
    if "geometry" not in data:
        raise InputError(f"scenario {path}: no geometry: section")
    return _build(PitGeometry, data["geometry"], f"scenario {path} geometry"), data
