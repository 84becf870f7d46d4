"""The whole mission through the real ROS graph on sim backends: `bin/speer sim` end to end.

Each run starts the world, the composed launcher graph and the bot as separate processes on this
test run's own ROS domain and walks the sequence; the recording is read back with an independent
decoder. (A full closed-loop landing is not yet reliable: see the mission's closing note.)
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any


def sim(repo: Path, out: Path, *args: str, timeout: float = 420.0) -> dict[str, Any]:
    r = subprocess.run(
        [str(repo / "bin" / "speer"), "sim", "--json", "--out", str(out), *args],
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
    # the selector screens every floor site through the solver (the D12 cannot soft-land 80 m down), or
    # the solver refuses the measured site with the impulse numbers: either way before anything moved
    assert ("unreachable" in rep["reason"]) or ("impulse" in rep["reason"] and "N*s" in rep["reason"])
    assert rep["failed_step"] in ("select_site", "solve") and "preload" not in [s["name"] for s in rep["steps"]]
    assert rep["safing"] == []  # nothing moved, nothing to make safe
