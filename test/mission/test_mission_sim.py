"""The whole mission through the real ROS graph on sim backends: `bin/speer sim` end to end.

Each run starts the world, the composed launcher graph and the bot as separate processes on this
test run's own ROS domain and walks the sequence; the recording is read back with an independent
decoder. Landings are judged on the world's truth (its LaunchTruth), never on what the launcher or
the bot believe; each fault drill must abort at its own step with the hardware left safe.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

STEPS = [
    "select_site", "measure_range", "solve", "upload_plan", "aim", "preload", "calibrate_gyro", "spin_up", "arm",
    "release", "measure_exit_speed", "uplink_trim", "track",
]
# every topic of the graph a mission must leave in its recording
MISSION_TOPICS = (
    "/clock", "/launcher/range", "/launcher/landing_site", "/launcher/site_overlay", "/launcher/camera/image_raw",
    "/launcher/solution", "/launcher/preload_state", "/launcher/wheel_state", "/launcher/aim_state",
    "/launcher/release", "/launcher/exit_speed", "/launcher/sequencer/status", "/bot/flight_state",
    "/bot/telemetry", "/bot/imu", "/bot/imu_raw", "/bot/image", "/diagnostics", "/sim/launch_truth",
    "/sim/bot_pose", "/sim/imu_samples", "/sim/actuator_events",
)


# Here the bot's process shares two cores with the world, the composed launcher and the recorder
# (in flight it is a computer of its own): starved, its rate stream can stall past the flight value
# of spin.gyro_timeout_s (1 s, config/spin.yaml; `make sim` keeps it): gaps of 1.5-2.5 s are seen
# here (an open problem, see the README). The missions allow 3 s.
SHARED_CPU = ("--param", "spin.gyro_timeout_s=3.0")


def sim(repo: Path, out: Path, *args: str, timeout: float = 420.0) -> dict[str, Any]:
    r = subprocess.run(
        [str(repo / "bin" / "speer"), "sim", "--json", "--out", str(out), *SHARED_CPU, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=dict(os.environ),
    )
    assert r.stdout.strip(), f"no report (status {r.returncode}): {r.stderr[-3000:]}"
    rep: dict[str, Any] = json.loads(r.stdout)
    rep["_status"] = r.returncode
    rep["_stderr"] = r.stderr
    return rep


def read_topics(path: Path) -> dict[str, int]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics: dict[str, int] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, _decoded in reader.iter_decoded_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    return topics


def test_a_wheel_that_cannot_reach_speed_aborts_at_spin_up_and_leaves_the_launcher_safe(
    repo: Path, tmp_path: Path
) -> None:
    rep = sim(repo, tmp_path / "out", "--param", "spin.sim_wheel_max_radps=[3.0, 12.566]")
    steps = [s["name"] for s in rep["steps"]]
    assert rep["outcome"] == "aborted" and rep["failed_step"] == "spin_up", (rep["reason"], rep["_stderr"][-2000:])
    assert rep["_status"] == 1 and not rep["released"]
    assert steps[:7] == ["select_site", "measure_range", "solve", "upload_plan", "aim", "preload", "calibrate_gyro"]
    assert all(s["status"] == "ok" for s in rep["steps"][:-1])
    # every safing action ran and succeeded: wheels stopped, spring detensioned, bot disarmed, latch closed
    assert len(rep["safing"]) == 4 and not any("FAILED" in s for s in rep["safing"]), rep["safing"]
    assert rep["plan"]["spring_compression_m"] > 0.0 and rep["range"]["count"] >= 5
    topics = read_topics(Path(rep["files"]["recording"]))
    for topic in (
        "/clock",
        "/launcher/range",
        "/launcher/solution",
        "/launcher/preload_state",
        "/launcher/wheel_state",
        "/bot/flight_state",
        "/bot/telemetry",
        "/diagnostics",
        "/launcher/sequencer/status",
    ):
        assert topics.get(topic, 0) > 0, (topic, sorted(topics))
    assert Path(rep["files"]["plot"]).is_file()


def test_paper_80m_with_the_real_d12_is_refused_before_any_preload(repo: Path, tmp_path: Path) -> None:
    rep = sim(repo, tmp_path / "out", "--scenario", "paper_80m")
    assert rep["outcome"] == "refused" and rep["_status"] == 2, (rep["reason"], rep["_stderr"][-2000:])
    # refused before anything moved: the selector screens every floor site through the solver (the
    # D12 cannot soft-land 80 m down), or the solver refuses the measured site with the impulse
    # numbers, or (the paper's 40 deg sun leaves the 80 m floor in the far wall's shadow) no lit,
    # level floor is in sight at all, which the selector says with its counts
    reason = rep["reason"]
    assert ("unreachable" in reason) or ("impulse" in reason and "N*s" in reason) or (
        "no acceptable site" in reason and "out of sight" in reason), reason
    # and the D12 is short of this pit whatever the camera sees: the solver's own numbers
    solve = subprocess.run([str(repo / "bin" / "speer"), "solve", "--lip-distance", "1.2", "--depth", "80", "--motor",
                            "D12"], capture_output=True, text=True, timeout=120)
    assert "feasible                       NO" in solve.stdout and "impulse needed" in solve.stdout, solve.stdout
    assert rep["failed_step"] in ("select_site", "solve") and "preload" not in [s["name"] for s in rep["steps"]]
    assert rep["safing"] == []  # nothing moved, nothing to make safe


def test_earth_field_test_flies_a_site_the_solver_plans_with_its_margin(repo: Path, tmp_path: Path) -> None:
    """The Arizona field test through the graph (E16, 1 kg, Flagstaff air, the public motor lot): the
    envelope screen (vacuum, no margin) passes lit sites beyond what the solver's error budget
    affords, so the selector asks the solver itself and passes over the one it refuses; the site it
    answers is planned, flown and lit. The landing is the lot's to decide (4.5 % land at 2 m/s in
    the Monte Carlo, README "Earth and Mars"): only its report is asserted."""
    rep = sim(repo, tmp_path / "out", "--seed", "1", "--scenario", "earth_field_test")
    why = (rep.get("outcome"), rep.get("failed_step"), rep.get("reason"), rep["_stderr"][-1500:])
    assert rep["released"] and rep["outcome"] in ("landed", "hard_landing"), why
    select = next(s for s in rep["steps"] if s["name"] == "select_site")
    assert "unplannable (solver)" in select["detail"], select
    solve = next(s for s in rep["steps"] if s["name"] == "solve")
    assert solve["status"] == "ok", solve
    assert rep["site"]["z_m"] == pytest.approx(-25.0, abs=0.6) and rep["range"]["count"] >= 5
    assert rep["telemetry_complete"] and rep["touchdown_speed_mps"] > 0.0, why


def _assert_landed(rep: dict[str, Any]) -> None:
    why = (rep.get("outcome"), rep.get("touchdown_speed_mps"), rep.get("released"), rep.get("reason"),
           rep.get("failed_step"), rep.get("track"), rep.get("_stderr", "")[-1500:])
    assert rep["outcome"] == "landed" and rep.get("_status", 0) == 0, why
    assert rep["released"] and rep["touchdown_speed_mps"] <= 2.0, why
    assert [s["name"] for s in rep["steps"]] == STEPS and all(s["status"] == "ok" for s in rep["steps"]), rep["steps"]
    # the bot fired where its plan, the exit it measured, the accepted trim and its igniter lead said,
    # to a few IMU samples; thrust then came this igniter's delay later (its spread is the world's)
    from speer_bot.flight.core import CoreConfig

    spread_ms = rep["motor"]["igniter_delay_ms"] - CoreConfig().igniter_lead_s * 1e3
    assert abs(rep["ignition_error_ms"] - spread_ms) < 3.0, (rep["ignition_error_ms"], spread_ms)
    assert abs(rep["exit_speed_error_mps"]) < 0.1 and rep["trim"]["accepted"]
    assert rep["landing_error_m"] < 4.0 and rep["telemetry_complete"]
    assert rep["track"]["final_state"] in ("LANDED", "SCIENCE") and rep["track"]["ignited"]
    # the bot's own IMU saw this igniter's delay (its flight log, delivered by CFDP, in the report)
    # (its value is not compared with the world's here: an ignition event that reaches a loaded world
    # late leaves samples already published unlit, which the bot reads as a longer delay)
    bm = rep["bot_measured"]
    assert bm and bm["igniter_delay_ms"] > 0.0 and bm["igniter_lead_ms"] == CoreConfig().igniter_lead_s * 1e3, bm
    assert 1.0 < bm["delta_v_mps"] < 30.0, bm


# the graph's own landing, the motor a calibrated lot: at the public figures' scatter a D12 lands about
# two bots in three whatever the graph does (README "Honest motors"; the closed loop's own tests)
CALIBRATED = ("--scenario", "test_pit_40m_calibrated_lot",
              "--param", "trajectory_solver.motor_lot_file=motor_lot_calibrated_target.yaml")


def test_test_pit_40m_lands_closed_loop_through_the_graph(repo: Path, tmp_path: Path) -> None:
    rep = sim(repo, tmp_path / "out", "--seed", "1", *CALIBRATED)
    _assert_landed(rep)
    files = rep["files"]
    for key in ("plot", "site_overlay", "report", "recording"):
        assert Path(files[key]).is_file() and Path(files[key]).stat().st_size > 0, key
    # the recording reads back with an independent decoder, every topic in it
    topics = read_topics(Path(files["recording"]))
    missing = [t for t in MISSION_TOPICS if not topics.get(t)]
    assert not missing, (missing, sorted(topics))
    assert topics == rep["recorded_topics"] or all(topics[t] >= 1 for t in rep["recorded_topics"] if t in topics)
    _assert_the_review_reproduces_the_report(Path(files["recording"]), rep, tmp_path)


def _assert_the_review_reproduces_the_report(mcap: Path, rep: dict[str, Any], tmp: Path) -> None:
    """bin/speer analyze on the mission's recording: the report's touchdown speed and ignition error
    from the recording alone, the IMU replayed through the flight core firing where the bot did, a
    self-contained HTML page; the same recording cut short still reviews and says so."""
    page = tmp / "review.html"
    p = subprocess.run([sys.executable, "-m", "speer_launcher.cli", "analyze", str(mcap), "--json", "--html",
                        str(page)], capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]
    rev = json.loads(p.stdout)
    assert rev["truth"]["touchdown_speed_mps"] == pytest.approx(rep["touchdown_speed_mps"], abs=1e-9)
    assert rev["truth"]["ignition_error_ms"] == pytest.approx(rep["ignition_error_ms"], abs=1e-6)
    assert rev["replay"]["done"] and abs(rev["replay"]["difference_ms"]) <= 2e3 / 1660.0, rev["replay"]
    assert "the bot's own samples" in rev["replay"]["source"]  # imu_bot1.csv came down with the flight log
    assert {f["topic"] for f in rev["findings"]} >= {"ignition", "touchdown", "imu", "link", "replay", "reconstruction"}
    # the flight from the bot's IMU and the light gates agrees with the world's touchdown within its 3 sigma
    rc = rev["reconstruction"]
    assert rc["done"] and rc["touchdown"], rc
    assert abs(rc["speed_error_vs_truth_mps"]) <= 3 * rc["touchdown_speed_sigma_mps"], rc
    assert rc["position_error_vs_truth_m"] <= 3 * float(np.linalg.norm(rc["touchdown_position_sigma_m"])), rc
    assert abs(rc["site_error_m"] - rev["truth"]["site_error_m"]) <= 3 * rc["site_error_sigma_m"], rc
    text = page.read_text()
    assert "data:image/png;base64," in text and "http" not in text.split("<body>", 1)[1]
    cut = tmp / "cut.mcap"
    cut.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 3])
    p = subprocess.run([sys.executable, "-m", "speer_launcher.cli", "analyze", str(cut), "--json"],
                       capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]
    short = json.loads(p.stdout)
    assert any("cut short" in m for m in short["missing"]) and len(short["missing"]) > len(rev["missing"])


def test_a_two_bot_campaign_from_the_papers_stand_off_flies_both_to_distinct_blind_sites(
    repo: Path, tmp_path: Path
) -> None:
    """From 5 m the floor is out of sight: both sites come from the prior map, blind, each planned
    with the map's height sigma and saying what landing it expects; the second keeps clear of the
    first in the map's frame although the rover turned for the first. The world's truth judges
    each flight; a blind bot may land hard (the prior's 1.5 m height sigma: README)."""
    rep = sim(repo, tmp_path / "out", "--scenario", "pit_40m_standoff", "--seed", "3", "--bots", "2",
              timeout=700.0)
    runs = rep["campaign"]
    assert len(runs) == 2, (rep.get("reason"), rep["_stderr"][-2000:])
    sites = []
    for r in runs:
        why = (r.get("outcome"), r.get("reason"), r.get("failed_step"), rep["_stderr"][-1500:])
        assert r["site"]["blind"] and r["site"]["height_sigma_m"] == pytest.approx(1.5, abs=0.1), why
        ranging = next(s for s in r["steps"] if s["name"] == "measure_range")
        assert ranging["status"] == "skipped" and "blind site" in ranging["detail"], why
        assert "blind target" in r["plan"]["reason"] and "expected to land" in r["plan"]["reason"], why
        assert r["outcome"] in ("landed", "hard_landing") and r["released"] and r["track"]["ignited"], why
        td, az = r["truth"]["touchdown"], r["truth"]["launch"]["launch_azimuth_rad"]
        # each touchdown is in the launch frame of its own launch: both into the terrain's
        sites.append((math.cos(az) * td["x_m"] - math.sin(az) * td["y_m"],
                      math.sin(az) * td["x_m"] + math.cos(az) * td["y_m"]))
        # it came down where the map sent it, to the map's horizontal error and the flight's spread
        assert r["landing_error_m"] < 5.0, why
    (xa, ya), (xb, yb) = sites
    assert math.hypot(xb - xa, yb - ya) > 2.0  # two places of the floor (the exclusion is 3 m between sites)
    # each bot's frames came down with their sidecars and went to the selector's map, which said
    # what it made of them (in this world the camera's render gives 2-3 coast frames: README)
    updates = rep["map"]["updates"]
    assert len(updates) == 2 and all(u["frames"] >= 1 and u["message"] for u in updates), updates


def _assert_safe_abort(rep: dict[str, Any], step: str) -> None:
    why = (rep.get("reason"), rep.get("_stderr", "")[-2000:])
    assert rep["outcome"] == "aborted" and rep["failed_step"] == step and rep["_status"] == 1, why
    assert not rep["released"], why
    names = [s["name"] for s in rep["steps"]]
    assert names == STEPS[: names.index(step) + 1] and all(s["status"] == "ok" for s in rep["steps"][:-1])
    # every safing action the launcher could take ran and none failed: the hardware is safe
    assert rep["safing"] and not any("FAILED" in s for s in rep["safing"]), rep["safing"]
    assert any(s.startswith("wheels stopped") for s in rep["safing"])


QUICK_GATE = ("--param", "sequencer.preflight_wait_s=5.0")  # a fault that stays: no need to wait 20 s for it


def _assert_preflight_refusal(rep: dict[str, Any], check: str, *words: str) -> None:
    """Refused at the gate, before anything moved, naming the failed check and what it saw."""
    why = (rep.get("reason"), rep.get("_stderr", "")[-2000:])
    assert rep["outcome"] == "refused" and rep["failed_step"] == "preflight" and rep["_status"] == 2, why
    assert not rep["released"] and [s["name"] for s in rep["steps"]] == ["preflight"], why
    assert f"{check}:" in rep["reason"] and all(w in rep["reason"] for w in words), rep["reason"]


def test_a_rangefinder_that_answers_nothing_is_refused_at_preflight(repo: Path, tmp_path: Path) -> None:
    """A rangefinder whose readings never arrive is a device down at idle: the preflight gate of
    launch_bot refuses the mission with the rangefinder's own account before any step runs."""
    rep = sim(repo, tmp_path / "out", "--param", "rangefinder.fault_dropout=1.0", *QUICK_GATE)
    _assert_preflight_refusal(rep, "backends_answering", "rangefinder", "not answering")


def test_a_stepper_stall_aborts_at_preload_and_detensions(repo: Path, tmp_path: Path) -> None:
    rep = sim(repo, tmp_path / "out", "--param", "preload.sim_stall_at_m=0.03")
    _assert_safe_abort(rep, "preload")
    assert "stall" in rep["reason"].lower(), rep["reason"]
    assert any(s.startswith("spring detensioned") for s in rep["safing"]), rep["safing"]


def test_a_bot_with_another_key_is_refused_at_preflight(repo: Path, tmp_path: Path) -> None:
    """The bot holds another key: its packets are forgeries to the launcher and the launcher's to it.
    Preflight sees no authentic bot on the link and refuses before a plan is uploaded."""
    other = tmp_path / "other.key"
    other.write_text("ab" * 32 + "\n")
    other.chmod(0o600)
    rep = sim(repo, tmp_path / "out", "--bot", f"link_key_file={other}", *QUICK_GATE)
    _assert_preflight_refusal(rep, "bot_on_link", "authentic")


def test_a_lost_link_during_spin_up_aborts_at_spin_up(repo: Path, tmp_path: Path) -> None:
    rep = sim(repo, tmp_path / "out", "--link-outage-at", "spin_up")
    _assert_safe_abort(rep, "spin_up")
    # the bot's gyro stream is what the spin-up needs from the link: its loss is the reason given
    assert rep["injected"] == ["link_outage"], rep["injected"]
    assert "bot rate lost" in rep["reason"] or "rest samples" in rep["reason"], rep["reason"]


def test_an_operator_abort_during_preload_detensions_the_spring(repo: Path, tmp_path: Path) -> None:
    rep = sim(repo, tmp_path / "out", "--abort-at", "preload")
    _assert_safe_abort(rep, "preload")
    assert rep["injected"] == ["operator_abort"] and "operator abort" in rep["reason"], rep["reason"]
    assert any(s.startswith("spring detensioned") for s in rep["safing"]), rep["safing"]


def test_a_launcher_killed_during_spin_up_is_restarted_safed_and_the_mission_lands(repo: Path, tmp_path: Path) -> None:
    """SIGKILL to the composed launcher with the spring loaded and the wheels turning (a brown-out):
    restarted on the same world it finds the hardware as it was left (the sim backends adopt the
    world's state, as the Tic and the Maestro keep theirs), preflight says no-go with the loaded
    spring, the turning wheels are ramped to a stop unasked, the operator's safing (detension, stop,
    disarm) clears it all, preflight says go, and the mission flown again lands."""
    out = tmp_path / "out"
    # 4 s into the spin-up: past its gyro calibration (wheels held), the wheels at speed
    rep = sim(repo, out, *CALIBRATED, "--kill-launcher-at", "spin_up", "--drill-delay", "4", timeout=600.0)
    assert rep["injected"] == ["launcher_kill"], rep["injected"]
    (kill,) = rep["kills"]
    assert "wheels" in kill and "rad/s" in kill, kill
    (restart,) = rep["restarts"]
    found = restart["found"]
    assert not found["go"] and "spring loaded" in found["failed"].get("spring_at_zero", ""), found
    assert "detension required" in found["failed"]["spring_at_zero"]
    safing = restart["safing"]
    assert safing["detension"].startswith("ok") and safing["wheels_stop"].startswith("ok"), safing
    # the bot was not armed yet (killed before arm): the disarm is answered, whatever the bot says
    assert "no answer" not in safing["disarm"] and "not available" not in safing["disarm"], safing
    assert restart["after_safing"]["go"], restart["after_safing"]
    log = (out / "logs" / "launcher.log").read_text(errors="replace")
    assert "found at start: spring loaded" in log  # the preload node, unasked, moved nothing and said so
    assert "found wheels turning at start" in log  # the spin node, and ramped them to a stop
    _assert_landed(rep)
