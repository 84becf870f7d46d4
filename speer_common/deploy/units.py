"""The systemd unit of each role: the launcher's composed bring-up, the bot's flight node.

ExecStart is `/bin/bash -c 'source <ROS> && source <workspace>/setup.bash && exec <python> <exe path> ...'`,
<exe path> = <prefix>/lib/speer/<exe>: what `ros2 run speer <exe>` runs (ros2run finds PREFIX/lib/PKG/EXE
and starts it), without the `ros2` Python process that would stay up as its parent (tens of MB on a
Pi Zero 2 W) and take the stop signal first. <python> is the interpreter that ran the install (the
venv's, with the role's pinned requirements), whichever shebang the build wrote into the script.
`bash -c`, not `-lc`: the environment is the sourced ROS setup files and the unit's own lines, never
the service account's login profile. systemd resolves /bin/bash, so
`systemd-analyze verify` checks the unit on a machine without the install.

Stop: SIGINT to the node alone (KillMode=mixed), as Ctrl-C on the bench: the launcher's sequencer
runs its abort safing for a mission before release (bounded by `shutdown_safing_timeout_s`, 120 s
by default: a detension takes up to 90 s), then each node safes its own device; TimeoutStopSec is
that bound plus STOP_MARGIN_S for the nodes' own safing, after which systemd sends SIGKILL.
The bot's flight loop thread asks SCHED_FIFO for itself: the unit grants the limits (LimitRTPRIO,
LimitMEMLOCK) and forces no policy on the process (its camera and link threads stay normal).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from speer_common.deploy.errors import DeployError
from speer_common.deploy.layout import ENV_FILE, KEY_FILE, ROLES, ROS_LOG_DIR, ROS_SETUP, Role, validate_exec_path

SEQUENCER_SAFING_DEFAULT_S = 120.0  # sequencer_node's ParamSpec default (test/deploy checks it)
STOP_MARGIN_S = 30.0  # after the sequencer's safing: every node's own device safing, then rclpy shutdown
BOT_STOP_TIMEOUT_S = 30.0  # the bot safes its igniter and disarms in well under a second; its pools join
RESTART_S = 5.0
START_LIMIT_INTERVAL_S = 300.0
START_LIMIT_BURST = 5  # a configuration error (exit 2) stops retrying after 5 starts in 5 min
# UNCONFIRMED: the priority the bot's flight loop requests is not in this tree yet; the limit must be
# at least that priority (a request above it fails with EPERM) and stays below the kernel's threads (99)
BOT_RTPRIO_LIMIT = 80
# the composed launcher's executor thread (its timers: the 50 Hz loops) at SCHED_RR: with a CPU hog on
# the other core the loop period's p99 was 27 ms at the normal policy, 24 ms at nice -10, 20.5 ms at
# SCHED_RR 10 (bench/bench_launcher_cpu.py); below the bot's and the kernel's threaded IRQs (50)
LAUNCHER_RT_PRIORITY = 10

# the launcher on its real devices, by their udev names (udev.py): bringup.yaml keeps the sim
# backends (make sim, the tests); a bench override is a drop-in (`systemctl edit speer-launcher`)
LAUNCHER_BACKENDS = {
    "rangefinder": "sf11_serial",
    "camera": "v4l2",
    "aim": "maestro_serial",
    "preload": "tic_serial",
    "spin": "maestro_serial",
    "exit_speed": "gpiod",
}
LAUNCHER_PARAMS = {
    "rangefinder.port": "/dev/speer/sf11",
    "preload.port": "/dev/speer/tic",
    "aim.port": "/dev/speer/maestro",
    "spin.port": "/dev/speer/maestro",  # one Maestro: the aim and spin nodes share its link in-process
    "ground_link.key_file": KEY_FILE,
    "ground_link.state_dir": ROLES["launcher"].state_dir,
}
BOT_PARAMS = {
    "imu_backend": "lsm6dsox_i2c",
    "igniter_backend": "gpio",
    "camera_backend": "v4l2",
    "modem_backend": "ec25_serial",
    "modem_port": "/dev/speer/ec25_at",
    "link_key_file": KEY_FILE,
    "store_dir": ROLES["bot"].state_dir,
}
BOT_NAMESPACE = "/bot"


def sequencer_safing_timeout_s(sequencer_yaml: Path | None) -> float:
    """`shutdown_safing_timeout_s` as the flight configuration sets it (config/sequencer.yaml), else
    the node's default."""
    if sequencer_yaml is None or not sequencer_yaml.is_file():
        return SEQUENCER_SAFING_DEFAULT_S
    try:
        data = yaml.safe_load(sequencer_yaml.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise DeployError(f"cannot read {sequencer_yaml}: {exc}") from exc
    params = (data.get("sequencer") or {}).get("ros__parameters") or {} if isinstance(data, dict) else {}
    value = params.get("shutdown_safing_timeout_s", SEQUENCER_SAFING_DEFAULT_S)
    if not isinstance(value, int | float) or isinstance(value, bool) or value <= 0:
        raise DeployError(f"{sequencer_yaml}: shutdown_safing_timeout_s must be a positive number, got {value!r}")
    return float(value)


def node_arguments(role: Role) -> list[str]:
    """The executable's arguments for a flight start of the role (no shell metacharacters but the
    bot's ground host, which bash expands from the environment file)."""
    if role.name == "launcher":
        args = [f"-b {node}={backend}" for node, backend in LAUNCHER_BACKENDS.items()]
        return [*args, *(f"-p {key}={value}" for key, value in LAUNCHER_PARAMS.items()),
                f"--rt-priority {LAUNCHER_RT_PRIORITY}"]
    args = ["--ros-args", "-r", f"__ns:={BOT_NAMESPACE}"]
    for key, value in BOT_PARAMS.items():
        args += ["-p", f"{key}:={value}"]
    # systemd turns $$ into $; bash then reads the launcher's address from ros.env
    return [*args, "-p", '"link_ground_host:=$${SPEER_GROUND_HOST}"']


def unit_text(role: Role, user: str, package_prefix: str, workspace_setup: str, safing_timeout_s: float,
              python: str = "/usr/bin/python3") -> str:
    """The unit file of `role`, running as `user` from the colcon install at `package_prefix`
    (<prefix>/lib/speer/<exe>, run by `python`) whose workspace environment is `workspace_setup`."""
    validate_exec_path(package_prefix, "package prefix")
    validate_exec_path(python, "python interpreter")
    validate_exec_path(workspace_setup, "workspace setup file")
    exe = f"{package_prefix}/lib/speer/{role.executable}"
    command = (f"source {ROS_SETUP} && source {workspace_setup} && exec {python} {exe} "
               + " ".join(node_arguments(role)))
    stop_s = safing_timeout_s + STOP_MARGIN_S if role.name == "launcher" else BOT_STOP_TIMEOUT_S
    lines = [
        f"# Written by `speer install --role {role.name}`; a reinstall overwrites it: change it with",
        f"# `systemctl edit {role.unit}` (a drop-in), not here.",
        "[Unit]",
        f"Description={role.description}",
        "Wants=network-online.target",
        "After=network-online.target",
        f"StartLimitIntervalSec={START_LIMIT_INTERVAL_S:g}",
        f"StartLimitBurst={START_LIMIT_BURST}",
        "",
        "[Service]",
        "Type=exec",
        f"User={user}",
        f"Group={user}",
        f"SupplementaryGroups={' '.join(role.groups)}",
        "# ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE (and the bot's SPEER_GROUND_HOST): the operator's",
        "# CLI on this computer sources the same file (set -a; . /etc/speer/ros.env)",
        f"EnvironmentFile={ENV_FILE}",
        f"Environment=ROS_LOG_DIR={ROS_LOG_DIR}",
        "Environment=PYTHONUNBUFFERED=1",
        "Environment=RCUTILS_COLORIZED_OUTPUT=0",
        "# the ROS environment is sourced here, not inherited: `ros2 run speer "
        f"{role.executable}` semantics, see speer_common/deploy/units.py",
        f"ExecStart=/bin/bash -c '{command}'",
        "StandardOutput=journal",
        "StandardError=journal",
        "Restart=on-failure",
        f"RestartSec={RESTART_S:g}",
        "KillMode=mixed",
        "KillSignal=SIGINT",
        f"TimeoutStopSec={stop_s:g}",
        f"# {stop_s:g} s: " + (f"the sequencer's shutdown_safing_timeout_s {safing_timeout_s:g} s plus "
                               f"{STOP_MARGIN_S:g} s for each node's own safing" if role.name == "launcher"
                               else "the bot's igniter safing, disarm and thread joins, with margin"),
    ]
    if role.name == "launcher":
        lines += [
            "# the executor thread requests SCHED_RR itself (bringup --rt-priority); only the limit is granted here",
            f"LimitRTPRIO={LAUNCHER_RT_PRIORITY}",
        ]
    if role.name == "bot":
        lines += [
            "# the flight loop thread requests SCHED_FIFO itself; only the limits are granted here",
            f"LimitRTPRIO={BOT_RTPRIO_LIMIT}",
            "LimitMEMLOCK=infinity",
        ]
    lines += [
        "NoNewPrivileges=yes",
        "ProtectSystem=full",
        "PrivateTmp=yes",
        "",
        "[Install]",
        "WantedBy=multi-user.target",
        "",
    ]
    return "\n".join(lines)
