"""`speer install`: the files of each role under --root, their content and modes, systemd-analyze
verify on the units, and every refusal as one line with exit status 2 (no root, no systemd, no user,
hostile names and paths, a flight key others could read). No test needs root, the network or systemd."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from speer_common.deploy import layout, units
from speer_common.deploy.plan import check_key
from speer_launcher.cli import install as install_cli
from speer_launcher.cli import main

REPO = Path(__file__).resolve().parents[2]


def _install(tmp_path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, str, str]:
    code = main(["install", *extra])
    out, err = capsys.readouterr()
    return code, out, err


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def _refused(code: int, err: str) -> None:
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("speer install: ") and "Traceback" not in err


@pytest.fixture
def root(tmp_path: Path) -> Path:
    return tmp_path / "root"


@pytest.fixture(autouse=True)
def workspace(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A colcon install of its own (isolated layout: install/speer + install/setup.bash), so the units'
    paths do not depend on where this checkout was built."""
    prefix = tmp_path / "ws" / "install" / "speer"
    (prefix / "lib" / "speer").mkdir(parents=True)
    (prefix.parent / "setup.bash").write_text("")
    monkeypatch.setattr(install_cli, "package_prefix", lambda: prefix)
    return prefix


def test_launcher_files_under_root(root: Path, workspace: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _install(root, capsys, "--role", "launcher", "--root", str(root))
    assert code == 0, err
    unit = (root / "etc/systemd/system/speer-launcher.service").read_text()
    for line in ("Restart=on-failure", "User=speer", "Group=speer", "StandardOutput=journal", "KillSignal=SIGINT",
                 "KillMode=mixed", f"TimeoutStopSec={units.SEQUENCER_SAFING_DEFAULT_S + units.STOP_MARGIN_S:g}",
                 "EnvironmentFile=/etc/speer/ros.env", "Environment=ROS_LOG_DIR=/var/log/speer/ros",
                 "WantedBy=multi-user.target", "StartLimitBurst=5"):
        assert line in unit.splitlines(), line
    exec_start = next(ln for ln in unit.splitlines() if ln.startswith("ExecStart="))
    assert exec_start.startswith("ExecStart=/bin/bash -c 'source /opt/ros/jazzy/setup.bash && source ")
    assert f"source {workspace.parent}/setup.bash && exec {sys.executable} {workspace}/lib/speer/bringup " in exec_start
    for node, backend in units.LAUNCHER_BACKENDS.items():
        assert f"-b {node}={backend}" in exec_start
    assert "-p ground_link.key_file=/etc/speer/link.key" in exec_start
    # the executor thread asks SCHED_RR itself (its timers are the 50 Hz loops): the unit grants the
    # limit and no more (no policy for the whole process, no locked memory: that is the bot's flight loop)
    assert f"--rt-priority {units.LAUNCHER_RT_PRIORITY}" in exec_start
    assert f"LimitRTPRIO={units.LAUNCHER_RT_PRIORITY}" in unit.splitlines()
    assert "LimitMEMLOCK" not in unit and "CPUSchedulingPolicy" not in unit

    rules = (root / "etc/udev/rules.d/99-speer.rules").read_text()
    maestro = next(ln for ln in rules.splitlines() if 'SYMLINK+="speer/maestro"' in ln)
    assert 'ATTRS{idVendor}=="1ffb"' in maestro and 'ATTRS{idProduct}=="0089|008a|008b|008c"' in maestro
    assert 'ENV{ID_USB_INTERFACE_NUM}=="00"' in maestro
    tic_usb = next(ln for ln in rules.splitlines() if 'SYMLINK+="speer/tic_usb"' in ln)
    assert 'ATTR{idProduct}=="00b3|00b5|00bd|00c3|00c9|00cb"' in tic_usb
    assert any('KERNEL=="ttyAMA0"' in ln and 'SYMLINK+="speer/sf11"' in ln for ln in rules.splitlines())
    assert any('KERNEL=="ttyAMA1"' in ln and 'SYMLINK+="speer/tic"' in ln for ln in rules.splitlines())
    assert 'KERNEL=="gpiochip*", GROUP="gpio", MODE="0660"' in rules
    assert "2c7c" not in rules  # the modem is the bot's

    assert "SystemMaxUse=200M" in (root / "etc/systemd/journald.conf.d/speer.conf").read_text()
    assert "/var/log/speer/ros/*.log" in (root / "etc/logrotate.d/speer").read_text()
    assert _mode(root / "var/lib/speer/launcher") == 0o700
    assert _mode(root / "var/log/speer/ros") == 0o750
    assert "ROS_DOMAIN_ID=0" in (root / "etc/speer/ros.env").read_text()
    assert not (root / "etc/speer/link.key").exists()  # never written
    assert "no flight key at /etc/speer/link.key" in out and "no systemctl" in out


def test_bot_files_under_root(root: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _install(root, capsys, "--role", "bot", "--root", str(root), "--user", "flight",
                              "--ground-host", "10.64.0.1", "--domain-id", "7")
    assert code == 0, err
    unit = (root / "etc/systemd/system/speer-bot.service").read_text()
    lines = unit.splitlines()
    for line in ("Restart=on-failure", "User=flight", f"LimitRTPRIO={units.BOT_RTPRIO_LIMIT}", "LimitMEMLOCK=infinity",
                 "KillSignal=SIGINT", "SupplementaryGroups=dialout gpio i2c video"):
        assert line in lines, line
    assert "CPUSchedulingPolicy" not in unit  # the loop thread asks SCHED_FIFO itself
    exec_start = next(ln for ln in lines if ln.startswith("ExecStart="))
    assert "/lib/speer/bot_node --ros-args -r __ns:=/bot" in exec_start
    assert "-p store_dir:=/var/lib/speer/bot" in exec_start and "-p modem_port:=/dev/speer/ec25_at" in exec_start
    assert '"link_ground_host:=$${SPEER_GROUND_HOST}"' in exec_start  # bash expands it, not systemd
    rules = (root / "etc/udev/rules.d/99-speer.rules").read_text()
    ec25 = next(ln for ln in rules.splitlines() if "speer/ec25_at" in ln)
    assert 'ATTRS{idVendor}=="2c7c"' in ec25 and 'ATTRS{idProduct}=="0125"' in ec25
    assert 'ENV{ID_USB_INTERFACE_NUM}=="02"' in ec25
    assert 'KERNEL=="i2c-[0-9]*", GROUP="i2c", MODE="0660"' in rules
    assert "speer/maestro" not in rules
    assert _mode(root / "var/lib/speer/bot") == 0o700
    env = (root / "etc/speer/ros.env").read_text()
    assert "ROS_DOMAIN_ID=7" in env and "SPEER_GROUND_HOST=10.64.0.1" in env
    assert "provision-bot --store /var/lib/speer/bot" in out


def test_reinstall_keeps_the_operators_environment_file(root: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _install(root, capsys, "--role", "launcher", "--root", str(root))[0] == 0
    env = root / "etc/speer/ros.env"
    env.write_text("ROS_DOMAIN_ID=42\n")
    code, out, _ = _install(root, capsys, "--role", "launcher", "--root", str(root), "--domain-id", "3")
    assert code == 0 and env.read_text() == "ROS_DOMAIN_ID=42\n" and "kept" in out


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze on this machine")
@pytest.mark.parametrize("role", ["launcher", "bot"])
def test_systemd_analyze_verifies_the_unit(role: str, root: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _install(root, capsys, "--role", role, "--root", str(root))[0] == 0
    unit = root / "etc/systemd/system" / layout.ROLES[role].unit
    res = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True, text=True, timeout=60)
    # verify prints unrelated host units' complaints too (a container's own /etc); ours must be clean
    ours = [ln for ln in (res.stdout + res.stderr).splitlines() if unit.name in ln]
    assert res.returncode == 0 and not ours, res.stdout + res.stderr


@pytest.mark.parametrize("user", ["../etc", "Speer", "a b", "root", "x" * 40, "-x", "sp;eer", ""])
def test_a_bad_user_name_is_refused(user: str, root: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _install(root, capsys, "--role", "launcher", "--root", str(root), f"--user={user}")
    _refused(code, err)
    assert not root.exists()


@pytest.mark.parametrize("bad", ["/", "a/../../etc", "x\ny", ""])
def test_a_hostile_root_is_refused(bad: str, capsys: pytest.CaptureFixture[str]) -> None:
    _refused(*_install(Path(), capsys, "--role", "bot", "--root", bad)[::2])


def test_a_root_whose_etc_leads_outside_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    outside = tmp_path / "outside"
    outside.mkdir()
    root = tmp_path / "root"
    root.mkdir()
    (root / "etc").symlink_to(outside)
    code, _, err = _install(root, capsys, "--role", "launcher", "--root", str(root))
    _refused(code, err)
    assert "outside" in err and not any(outside.iterdir())


@pytest.mark.parametrize("args, what", [(["--domain-id", "200"], "--domain-id"),
                                        (["--ground-host", "a;rm -rf /"], "--ground-host")])
def test_bad_values_are_refused(args: list[str], what: str, root: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _install(root, capsys, "--role", "bot", "--root", str(root), *args)
    _refused(code, err)
    assert what in err


def test_without_root_a_non_root_user_is_refused(monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    monkeypatch.setattr(install_cli, "write_plan", _must_not_run)
    code, _, err = _install(Path(), capsys, "--role", "launcher")
    _refused(code, err)
    assert "must run as root" in err


def test_without_systemd_the_install_is_refused(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    monkeypatch.setattr(install_cli, "SYSTEMD_RUN_DIR", str(tmp_path / "no_systemd"))
    monkeypatch.setattr(install_cli, "write_plan", _must_not_run)
    code, _, err = _install(Path(), capsys, "--role", "bot")
    _refused(code, err)
    assert "does not run systemd" in err


def test_a_missing_user_is_named_with_the_command_that_creates_it(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    ros_setup = tmp_path / "setup.bash"
    ros_setup.write_text("")
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    monkeypatch.setattr(install_cli, "SYSTEMD_RUN_DIR", str(tmp_path))
    monkeypatch.setattr(layout, "ROS_SETUP", str(ros_setup))
    monkeypatch.setattr(install_cli, "write_plan", _must_not_run)
    code, _, err = _install(Path(), capsys, "--role", "launcher", "--user", "speer_no_such_user")
    _refused(code, err)
    assert "'speer_no_such_user' does not exist: useradd --system" in err


def _must_not_run(*_args: object, **_kwargs: object) -> list[str]:
    raise AssertionError("a refused install wrote files")


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604])
def test_a_key_others_can_read_is_refused_and_nothing_written(mode: int, root: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    key = root / "etc/speer/link.key"
    key.parent.mkdir(parents=True)
    key.write_text("00" * 32 + "\n")
    key.chmod(mode)
    code, _, err = _install(root, capsys, "--role", "launcher", "--root", str(root))
    _refused(code, err)
    assert f"mode {mode:o}" in err and "chmod 600" in err
    assert not (root / "etc/systemd").exists()


def test_a_private_key_is_accepted(root: Path, capsys: pytest.CaptureFixture[str]) -> None:
    key = root / "etc/speer/link.key"
    key.parent.mkdir(parents=True)
    key.write_text("00" * 32 + "\n")
    key.chmod(0o600)
    code, out, err = _install(root, capsys, "--role", "bot", "--root", str(root))
    assert code == 0, err
    assert "flight key /etc/speer/link.key: mode 600" in out
    assert key.read_text() == "00" * 32 + "\n"


def test_a_key_of_another_user_is_refused() -> None:
    with pytest.raises(ValueError, match="belongs to uid 0"):
        check_key(0o100600, 0, "speer", 999)


def test_the_real_install_runs_reload_enable_and_udev_but_never_start() -> None:
    plan_cmds = install_cli.system_commands(_plan("launcher"))
    assert ["systemctl", "daemon-reload"] in plan_cmds
    assert ["systemctl", "enable", "speer-launcher.service"] in plan_cmds
    assert ["udevadm", "control", "--reload"] in plan_cmds
    assert not any("start" in c or "restart" in c for cmd in plan_cmds for c in cmd)


def _plan(role: str) -> install_cli.Plan:
    from speer_common.deploy.plan import build_plan

    return build_plan(layout.ROLES[role], "speer", "/opt/speer/install/speer", "/opt/speer/install/setup.bash", 120.0)


# --- the installer's paths and parameters are the nodes' own ----------------------------------------------------------

def _specs(module_name: str) -> dict[str, object]:
    """name -> default of every literal `ParamSpec("name", default, ...)` in a node's source: read from
    the file, so the check needs neither rclpy nor the built messages."""
    import ast

    path = REPO / (module_name.replace(".", "/") + ".py")
    out: dict[str, object] = {}
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if (isinstance(node, ast.Call) and getattr(node.func, "id", "") == "ParamSpec" and len(node.args) >= 2
                and isinstance(node.args[0], ast.Constant)):
            try:
                out[str(node.args[0].value)] = ast.literal_eval(node.args[1])
            except ValueError:
                out[str(node.args[0].value)] = None  # a computed default: the name is what matters
    return out


def test_state_dirs_and_the_safing_bound_are_the_nodes_defaults() -> None:
    assert _specs("speer_bot.nodes.bot_node")["store_dir"] == layout.ROLES["bot"].state_dir
    assert _specs("speer_launcher.nodes.ground_link_node")["state_dir"] == layout.ROLES["launcher"].state_dir
    seq = _specs("speer_launcher.nodes.sequencer_node")
    assert seq["shutdown_safing_timeout_s"] == units.SEQUENCER_SAFING_DEFAULT_S
    assert units.sequencer_safing_timeout_s(REPO / "config/sequencer.yaml") == units.SEQUENCER_SAFING_DEFAULT_S
    assert layout.KEY_FILE in (REPO / "config/link.yaml").read_text()


def test_the_units_name_existing_nodes_and_parameters() -> None:
    nodes = yaml.safe_load((REPO / "config/bringup.yaml").read_text())["nodes"]
    assert set(units.LAUNCHER_BACKENDS) <= set(nodes)
    for key in units.LAUNCHER_PARAMS:
        node, _, param = key.partition(".")
        module = nodes[node]["class"].partition(":")[0]
        assert param in _specs(module), key
    assert set(units.BOT_PARAMS) | {"link_ground_host"} <= set(_specs("speer_bot.nodes.bot_node"))


def test_a_configured_safing_bound_sets_the_stop_timeout(tmp_path: Path) -> None:
    f = tmp_path / "sequencer.yaml"
    f.write_text("sequencer:\n  ros__parameters:\n    shutdown_safing_timeout_s: 200.0\n")
    assert units.sequencer_safing_timeout_s(f) == 200.0
    text = units.unit_text(layout.ROLES["launcher"], "speer", "/opt/s/install/speer", "/opt/s/install/setup.bash",
                           200.0)
    assert "TimeoutStopSec=230" in text.splitlines()


def test_a_prefix_systemd_or_bash_would_read_is_refused() -> None:
    with pytest.raises(ValueError, match="package prefix"):
        units.unit_text(layout.ROLES["bot"], "speer", "/opt/my speer/$HOME", "/opt/s/setup.bash", 120.0)
