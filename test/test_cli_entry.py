"""`bin/speer`'s entry point: a missing subcommand module is "not built yet", a missing import under
it is named as what it is (it used to say "not built yet" for a missing cv2 or numpy too)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from speer_launcher import cli


def _register(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, name: str, module: str, source: str | None) -> None:
    if source is not None:
        (tmp_path / f"{module}.py").write_text(source, encoding="utf-8")
        monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(cli.SUBCOMMANDS, name, (module, f"probe {name}"))
    monkeypatch.delitem(sys.modules, module, raising=False)


def test_absent_subcommand_module_is_not_built_yet(monkeypatch, tmp_path, capsys) -> None:
    _register(monkeypatch, tmp_path, "ghost", "speer_sim.campaign.cli_ghost_probe", None)
    assert cli.main(["ghost"]) == 3
    err = capsys.readouterr().err.strip()
    assert err == "speer ghost: not built yet (speer_sim.campaign.cli_ghost_probe is missing)"


def test_missing_third_party_module_is_a_missing_dependency(monkeypatch, tmp_path, capsys) -> None:
    _register(monkeypatch, tmp_path, "needs", "speer_probe_needs_dep", "import speer_no_such_dependency_xyz.sub\n")
    assert cli.main(["needs"]) == 4
    err = capsys.readouterr().err.strip()
    assert err == (
        "speer needs: missing dependency 'speer_no_such_dependency_xyz' "
        "(install requirements/python.txt / run make setup)"
    )
    assert "not built yet" not in err


def test_a_real_dependency_hidden_from_a_real_subcommand_is_named(monkeypatch, capsys) -> None:
    """`speer envelope` needs scipy (the envelope's root finder, imported where it is used): with
    scipy unimportable the CLI names scipy, not the envelope."""
    for mod in [m for m in sys.modules if m == "scipy" or m.startswith("scipy.")]:
        monkeypatch.delitem(sys.modules, mod)
    for mod in ("speer_launcher.cli.envelope", "speer_launcher.flight_dynamics.envelope"):
        monkeypatch.delitem(sys.modules, mod, raising=False)  # re-imported; fails at `from scipy...` when run
    monkeypatch.setitem(sys.modules, "scipy", None)  # import scipy -> ModuleNotFoundError(name='scipy')
    assert cli.main(["envelope"]) == 4
    assert "missing dependency 'scipy'" in capsys.readouterr().err


def test_missing_project_module_under_a_subcommand_is_a_broken_install(monkeypatch, tmp_path, capsys) -> None:
    _register(monkeypatch, tmp_path, "broken", "speer_probe_broken", "import speer_common.no_such_module_xyz\n")
    assert cli.main(["broken"]) == 4
    err = capsys.readouterr().err.strip()
    assert "project module 'speer_common.no_such_module_xyz' is missing (imported by speer_probe_broken" in err
