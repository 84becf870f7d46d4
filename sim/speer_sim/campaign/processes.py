"""The child processes of a simulated mission: where `ros2 run` finds each executable, their argv,
their logs, and a stop that leaves none running."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any


class MissionError(RuntimeError):
    """The mission could not be run (a process died at start, the graph never came up)."""


def executable(name: str, package: str = "speer") -> str:
    """Where `ros2 run PACKAGE NAME` finds the executable (the flight nodes are speer's, the world speer_sim's)."""
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix(package), "lib", package, name)


def ros_param(key: str, value: Any) -> list[str]:
    if isinstance(value, bool):
        value = "true" if value else "false"
    return ["-p", f"{key}:={value}"]


class Processes:
    """The child processes of one mission, each with its log file; stop() leaves none running."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.argv: dict[str, list[str]] = {}
        self._logs: list[Any] = []
        self._started: dict[str, float] = {}
        self.stop_s: dict[str, float] = {}  # stop(): how long each took to exit (inf: killed)

    def start(self, name: str, argv: list[str]) -> None:
        mode = "ab" if name in self.argv else "wb"  # a restart appends to this run's log of the process
        log = open(self.log_dir / f"{name}.log", mode)  # noqa: SIM115 - closed in stop()
        self._logs.append(log)
        self.argv[name] = list(argv)
        self.procs[name] = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self._started[name] = time.monotonic()

    def cpu(self) -> dict[str, dict[str, float]]:
        """Each running process's CPU since its (last) start: user + system seconds, wall seconds and
        their ratio (cores), read from /proc (empty where there is none). Threads are included; child
        processes are not (every node process here is one Python process). rss_peak_mb: VmHWM, the
        process's peak resident set (NaN where /proc does not say)."""
        out: dict[str, dict[str, float]] = {}
        tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        for name, p in self.procs.items():
            try:
                stat = Path(f"/proc/{p.pid}/stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rfind(")") + 2 :].split()  # after "pid (comm) ": field 3 onwards
            cpu_s = (int(fields[11]) + int(fields[12])) / tick  # utime, stime (fields 14, 15)
            wall_s = time.monotonic() - self._started[name]
            out[name] = {"cpu_s": round(cpu_s, 2), "wall_s": round(wall_s, 2),
                         "cores": round(cpu_s / wall_s, 3) if wall_s > 0 else 0.0,
                         "rss_peak_mb": _peak_rss_mb(p.pid)}
        return out

    def kill(self, name: str) -> int:
        """SIGKILL one process group, no chance to clean up (a power cut); returns its status."""
        p = self.procs.pop(name)
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        return p.wait(timeout=10.0)

    def relaunch(self, name: str, params: dict[str, Any] | None = None) -> None:
        """Start a process again with the argv it last had (after end or kill), each `-p key=value`
        of `params` set anew (added where it was not given)."""
        argv = list(self.argv[name])
        for key, value in (params or {}).items():
            item = f"{key}={value}"
            at = [i for i in range(1, len(argv)) if argv[i - 1] == "-p" and argv[i].split("=", 1)[0] == key]
            if at:
                argv[at[-1]] = item
            else:
                argv += ["-p", item]
        self.start(name, argv)

    def end(self, name: str) -> None:
        """Stop one process (SIGINT, then SIGKILL after 10 s)."""
        p = self.procs.pop(name)
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5.0)

    def restart(self, name: str, argv: list[str]) -> None:
        self.end(name)
        self.start(name, argv)

    def dead(self) -> dict[str, int]:
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def tail(self, name: str, n: int = 6) -> str:
        try:
            lines = (self.log_dir / f"{name}.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(lines[-n:])

    def stop(self, timeout_s: float = 10.0, last: tuple[str, ...] = ("sim_world",)) -> None:
        """SIGINT to every process, those named in `last` (the world) once the others have gone:
        time keeps running while the launcher and the bot safe and stop, as it does on the real
        system (a node waiting out a sim-time bound under a stopped /clock waits for ever); each
        group gets timeout_s, then SIGKILL."""
        first = [n for n in self.procs if n not in last]
        for group in (first, [n for n in self.procs if n in last]):
            t0 = time.monotonic()
            for n in group:
                if self.procs[n].poll() is None:
                    os.killpg(self.procs[n].pid, signal.SIGINT)
            deadline = t0 + timeout_s
            for n in group:
                p = self.procs[n]
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                    self.stop_s[n] = round(time.monotonic() - t0, 1)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait(timeout=5.0)
                    self.stop_s[n] = math.inf  # killed
        for log in self._logs:
            log.close()


def free_udp_ports(n: int) -> list[int]:
    """n distinct free UDP ports on loopback (the link of this run, never another run's)."""
    import socket

    socks, ports = [], []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        socks.append(s)
        ports.append(int(s.getsockname()[1]))
    for s in socks:
        s.close()
    return ports


def _peak_rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return round(int(line.split()[1]) / 1024.0, 1)
    except (OSError, ValueError, IndexError):
        pass
    return float("nan")
