"""`speer bot-replay` on the shipped fixtures (test/fixtures/make_bot_fixtures.py made them from the
simulated world): the same core the bot flies, on a launch, a bench drop and a rover ride."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from speer_launcher.cli import main

FIX = Path(__file__).resolve().parent / "fixtures"
PLAN = FIX / "bot_launch_plan.json"


def _replay(capsys: pytest.CaptureFixture[str], imu: str, *extra: str) -> dict[str, Any]:
    assert main(["bot-replay", "--imu", str(FIX / imu), "--plan", str(PLAN), "--json", *extra]) == 0
    out: dict[str, Any] = json.loads(capsys.readouterr().out)
    return out


def test_the_launch_log_fires_within_one_sample_period_of_the_true_instant(capsys: pytest.CaptureFixture[str]) -> None:
    truth = json.loads((FIX / "bot_launch_truth.json").read_text())
    r = _replay(capsys, "bot_launch_imu.csv", "--armed")
    assert r["ignite_at_s"] is not None and r["held_inhibit"] is None
    assert abs(r["ignite_at_s"] - truth["ideal_ignite_at_s"]) <= 1.0 / truth["odr_hz"]
    assert r["ignite_at_s"] == pytest.approx(truth["core_ignite_at_s"], abs=1e-6)  # the CSV's rounding only
    assert [tr["to"] for tr in r["transitions"]] == [
        "PLAN_LOADED",
        "ARMED",
        "LAUNCHED",
        "COAST",
        "BURN",
        "LANDED",
        "SCIENCE",
    ]
    assert all(tr["reason"] for tr in r["transitions"])
    assert abs(r["exit_at_s"] - truth["separation_t_s"]) < 0.3e-3
    assert r["odr_hz"] == 1660.0 and r["gyro_calibrated"]


def test_the_block_size_does_not_change_the_replay(capsys: pytest.CaptureFixture[str]) -> None:
    a = _replay(capsys, "bot_launch_imu.csv", "--armed", "--block-s", "0.002")
    b = _replay(capsys, "bot_launch_imu.csv", "--armed", "--block-s", "5")
    assert a["transitions"] == b["transitions"] and a["ignite_at_s"] == b["ignite_at_s"]


def test_the_launch_log_without_arming_never_fires(capsys: pytest.CaptureFixture[str]) -> None:
    r = _replay(capsys, "bot_launch_imu.csv")
    assert r["ignite_at_s"] is None
    assert r["held_inhibit"].startswith("safed: flying unarmed")
    assert r["final_state"] == "SAFED" and not r["inhibits"]["armed"]


@pytest.mark.parametrize("imu", ["bot_drop_imu.csv", "bot_rover_imu.csv"])
def test_drops_and_rover_rides_never_fire(capsys: pytest.CaptureFixture[str], imu: str) -> None:
    r = _replay(capsys, imu, "--armed")
    assert r["ignite_at_s"] is None and r["held_inhibit"] is not None
    assert r["counters"]["pulses"] >= 1  # there was something to refuse
    assert any("implausible" in tr["reason"] for tr in r["transitions"])


def test_text_output_names_the_ignition(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bot-replay", "--imu", str(FIX / "bot_drop_imu.csv"), "--plan", str(PLAN), "--armed"]) == 0
    out = capsys.readouterr().out
    assert "ARMED -> LAUNCHED" in out and out.strip().endswith("ignite_at_s null (held: armed)")


def test_bad_inputs_are_refused_with_a_reason(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("t,ax,ay,az,gx,gy,gz\n0,0,0,0,0,0,0\n")
    assert main(["bot-replay", "--imu", str(bad_csv), "--plan", str(PLAN)]) == 2
    assert "header must be" in capsys.readouterr().err
    plan = json.loads(PLAN.read_text())
    plan["ignition_time_s"] = plan["coast_time_s"] + 0.5
    bad_plan = tmp_path / "plan.json"
    bad_plan.write_text(json.dumps(plan))
    assert main(["bot-replay", "--imu", str(FIX / "bot_drop_imu.csv"), "--plan", str(bad_plan)]) == 2
    assert "outside the coast" in capsys.readouterr().err
    back = tmp_path / "back.csv"
    back.write_text("t_s,ax,ay,az,gx,gy,gz\n0.1,0,0,1.6,0,0,0\n0.05,0,0,1.6,0,0,0\n")
    assert main(["bot-replay", "--imu", str(back), "--plan", str(PLAN)]) == 2
    assert "increasing" in capsys.readouterr().err
