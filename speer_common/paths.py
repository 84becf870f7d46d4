"""Where configuration lives: $SPEER_CONFIG_DIR, the source tree, or the installed share dir."""

from __future__ import annotations

import os
from pathlib import Path

_SOURCE_CONFIG = Path(__file__).resolve().parents[1] / "config"


def config_dir() -> Path:
    env = os.environ.get("SPEER_CONFIG_DIR")
    if env:
        return Path(env)
    if _SOURCE_CONFIG.is_dir():
        return _SOURCE_CONFIG
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("speer")) / "config"
