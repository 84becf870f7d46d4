"""The mission runner's process table: a relaunch keeps the argv it had and sets the parameters asked
anew (a restarted launcher's rangefinder draws its own noise, not the stream it drew before)."""

from __future__ import annotations

import sys
from pathlib import Path

from speer_sim.campaign.processes import Processes


def test_a_relaunch_sets_the_parameters_asked_and_keeps_the_rest(tmp_path: Path) -> None:
    procs = Processes(tmp_path)
    try:
        argv = [sys.executable, "-c", "import sys; print(sys.argv[1:])", "-p", "rangefinder.seed=3", "-p",
                "camera.rate_hz=0.2"]
        procs.start("echo", argv)
        procs.procs["echo"].wait(timeout=30)
        procs.relaunch("echo", {"rangefinder.seed": 7922, "spin.gyro_timeout_s": 3.0})
        procs.procs["echo"].wait(timeout=30)
        assert procs.argv["echo"] == [*argv[:4], "rangefinder.seed=7922", "-p", "camera.rate_hz=0.2", "-p",
                                      "spin.gyro_timeout_s=3.0"]
        procs.relaunch("echo")  # nothing asked: the argv as it last was
        procs.procs["echo"].wait(timeout=30)
        assert procs.argv["echo"][4] == "rangefinder.seed=7922"
    finally:
        procs.stop()
    log = (tmp_path / "echo.log").read_text()
    assert "'rangefinder.seed=3'" in log and log.count("'rangefinder.seed=7922'") == 2  # a restart appends
