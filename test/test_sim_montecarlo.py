"""Plan-and-fly: the solver's plan lands in the independent simulator; a wrong plan does not."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from speer_launcher.cli import main
from speer_sim import montecarlo as mc
from speer_sim import scenario


def _quiet(n: int) -> mc.Draws:
    z = np.zeros(n)
    return mc.Draws(z, z, np.ones(n), z, z, z, z, z)


@pytest.fixture(scope="module")
def nominal() -> tuple[scenario.Scenario, list]:  # type: ignore[type-arg]
    sc = scenario.load("test_pit_40m")
    r, el = mc.measure(sc, _quiet(1))
    return sc, mc.plan_all(sc, r, el, "finite", None, 1)


def test_noiseless_plan_lands_softly(nominal) -> None:  # type: ignore[no-untyped-def]
    sc, plans = nominal
    assert plans[0].feasible
    b = mc.fly_plans(sc, plans, _quiet(1), mc.launcher_params())
    assert b.touchdown_speed_mps[0] < 1.0
    assert b.landing_error_m[0] < 0.5
    assert b.launch_speed_mps[0] == pytest.approx(plans[0].launch_speed_mps, rel=2e-3)


@pytest.mark.parametrize(
    "bug",
    [
        lambda p: replace(p, ignition_time_s=p.ignition_time_s + 0.1),
        lambda p: replace(p, wheel_speeds_radps=(p.wheel_speeds_radps[1], p.wheel_speeds_radps[0])),
        lambda p: replace(p, cone_angle_rad=p.cone_angle_rad * 0.7),
        lambda p: replace(p, stepper_target_microsteps=int(p.stepper_target_microsteps * 1.05)),
    ],
)
def test_a_solver_bug_shows_as_a_hard_landing(nominal, bug) -> None:  # type: ignore[no-untyped-def]
    sc, plans = nominal
    b = mc.fly_plans(sc, [bug(plans[0])], _quiet(1), mc.launcher_params())
    assert not b.touchdown_speed_mps[0] <= 2.0


def test_monte_carlo_is_reproducible_and_reports_everything() -> None:
    a = mc.summary(mc.run("test_pit_40m", 40, seed=5, workers=1))
    b = mc.summary(mc.run("test_pit_40m", 40, seed=5, workers=1))
    assert a["touchdown_speed_mps"] == b["touchdown_speed_mps"]
    for key in (
        "runs",
        "landed_fraction",
        "soft_fraction",
        "touchdown_speed_mps",
        "landing_error_m",
        "runs_per_s",
        "baseline",
    ):
        assert key in a
    assert a["runs"] == 40
    assert 0.0 <= a["soft_fraction"] <= a["landed_fraction"] <= 1.0
    assert a["baseline"]["touchdown_speed_mps"]["p50"] > 0.0


def test_paper_80m_is_infeasible_with_a_d12() -> None:
    s = mc.summary(mc.run("paper_80m", 8, seed=1, workers=1))
    assert s["landed_fraction"] == 0.0
    assert s["feasible_fraction"] == 0.0
    assert any("impulse" in k or "depth" in k for k in s["infeasible_reasons"])


def test_cli_json_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "mc.png"
    rc = main(
        [
            "montecarlo",
            "--scenario",
            "test_pit_40m",
            "--runs",
            "30",
            "--seed",
            "2",
            "--workers",
            "1",
            "--json",
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["runs"] == 30 and png.stat().st_size > 10000
    assert math.isfinite(out["touchdown_speed_mps"]["p95"])
    assert main(["montecarlo", "--scenario", "no_such_pit", "--runs", "3"]) == 2
