"""The whole mission through the real ROS graph on sim backends: `bin/speer sim` end to end.

Each run starts the world, the composed launcher graph and the bot as separate processes on this
test run's own ROS domain, flies the default scenario with the closed loop and judges the landing
on the world's truth. The recording is read back with an independent decoder.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest


def sim(repo: Path, out: Path, *args: str, timeout: float = 420.0) -> dict:  # type: ignore[type-arg]
    env = dict(os.environ)
    r = subprocess.run(
        [str(repo / "bin" / "speer"), "sim", "--json", "--out", str(out), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    assert r.stdout.strip(), f"no report (status {r.returncode}): {r.stderr[-3000:]}"
    rep = json.loads(r.stdout)
    rep["_status"] = r.returncode
    rep["_stderr"] = r.stderr
    return rep


@pytest.mark.parametrize("seed", [1, 2])
def test_pit_40m_lands_softly_with_the_closed_loop(repo: Path, tmp_path: Path, seed: int) -> None:
    rep = sim(repo, tmp_path / "out", "--seed", str(seed))
    assert rep["outcome"] == "landed", (rep.get("reason"), rep["steps"], rep["_stderr"][-2000:])
    assert rep["_status"] == 0
    assert rep["touchdown_speed_mps"] <= 2.0
    assert rep["landing_error_m"] < 3.0
    assert abs(rep["ignition_error_ms"]) < 2.0  # within about one IMU sample period (0.6 ms) plus the trim's grid
    assert abs(rep["exit_speed_error_mps"]) < 0.05
    assert rep["telemetry_complete"] is True
    names = [s["name"] for s in rep["steps"]]
    assert names[:3] == ["select_site", "measure_range", "solve"] and "release" in names and names[-1] == "track"
    assert all(s["status"] in ("ok", "open_loop", "skipped") for s in rep["steps"])
    for key in ("recording", "plot", "report"):
        assert Path(rep["files"][key]).is_file(), key
    if seed == 1:
        _recording_reads_back(Path(rep["files"]["recording"]))


def _recording_reads_back(path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics: dict[str, int] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, _decoded in reader.iter_decoded_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    for topic in (
        "/clock",
        "/sim/bot_pose",
        "/launcher/solution",
        "/launcher/exit_speed",
        "/bot/flight_state",
        "/bot/telemetry",
        "/launcher/range",
        "/diagnostics",
    ):
        assert topics.get(topic, 0) > 0, (topic, sorted(topics))


def test_paper_80m_with_the_real_d12_is_refused_before_any_preload(repo: Path, tmp_path: Path) -> None:
    rep = sim(repo, tmp_path / "out", "--scenario", "paper_80m")
    assert rep["outcome"] == "refused" and rep["_status"] == 2
    assert "impulse" in rep["reason"] and "N*s" in rep["reason"]
    assert [s["name"] for s in rep["steps"]] == ["select_site", "measure_range", "solve"]
