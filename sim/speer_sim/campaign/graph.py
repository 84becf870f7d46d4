"""The mission's graph: the world, the composed launcher and the bot as separate processes on the
run's own ROS domain and link ports, and the operator's calls into it (a new bot in the world,
the ground link's next session)."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from speer_common.link.auth import CounterState
from speer_sim.campaign.processes import MissionError, Processes, executable, free_udp_ports, ros_param

if TYPE_CHECKING:
    from speer_sim.campaign.mission_runner import MissionOptions

WORLD_TICK_HZ = 100.0
NO_FLIGHT_S = 10.0  # sim s after a reported release with the bot still loaded: the world refused it
# Sim s the world integrates behind /clock: a node's stamp (the release, a wheel command) is its clock,
# which lags /clock by its executor's latency. On this 2-core machine, with three busy processes, that
# latency was seen at 120-180 ms at the release (the ground link receiving the armed bot's first frames
# in the same process); 0.1 s rejected 4 releases in 10 missions, the flight then lost.
LAUNCHER_SLACK_S = 0.3


def world_defaults(time_scale: float) -> dict[str, Any]:
    """The world's clock for a mission: lockstep (sim time never jumps when a tick is late, so a
    loaded machine slows the mission instead of starving its nodes), and the truth integrated
    LAUNCHER_SLACK_S of sim time behind /clock, so a release stamped by a node whose clock lags
    the world by up to that much still lands at its stamp."""
    ticks = max(2, math.ceil(LAUNCHER_SLACK_S * WORLD_TICK_HZ / float(time_scale)))
    return {"clock_mode": "lockstep", "tick_hz": WORLD_TICK_HZ, "physics_lag_ticks": ticks}


def start_graph(opts: MissionOptions, procs: Processes) -> None:
    world = [
        executable("sim_world_node", "speer_sim"),
        "--ros-args",
        *ros_param("scenario", opts.scenario),
        *ros_param("seed", opts.seed),
        *ros_param("time_scale", float(opts.time_scale)),
    ]
    for k, v in {**world_defaults(opts.time_scale), **opts.world_params}.items():
        world += ros_param(k, v)
    procs.start("sim_world", world)
    bringup = [executable("bringup"), "--use-sim-time"]
    if opts.bringup_config:
        bringup += ["--config", opts.bringup_config]
    for node, backend in opts.backends.items():
        bringup += ["-b", f"{node}={backend}"]
    # the launcher's own view of the pit (its map) is the scenario's; the world plays the truth
    for node, key in (("trajectory_solver", "scenario"), ("site_selector", "scenario"), ("camera", "scenario")):
        bringup += ["-p", f"{node}.{key}={opts.scenario}"]
    ground_port, bot_port = free_udp_ports(2)
    ground_sees_bot_at, bot_sees_ground_at = bot_port, ground_port
    if opts.link_outage_at:  # the link through a fault relay (speer_sim/emulators/udp_relay.py)
        from speer_sim.emulators.udp_relay import UdpRelay

        opts.relay = UdpRelay(ground_addr=("127.0.0.1", ground_port), bot_addr=("127.0.0.1", bot_port)).start()
        ground_sees_bot_at = opts.relay.ground_side_address[1]
        bot_sees_ground_at = opts.relay.bot_side_address[1]
    from speer_sim.world import scenario as scenario_mod

    sc = scenario_mod.load(opts.scenario)
    azimuth = sc.launcher_pose.azimuth_rad
    if sc.prior_map is not None and "site_selector.prior_map" not in opts.launcher_params:
        # the orbital DTM the operator brings: made from the world's terrain with its stated errors
        map_file = opts.out_dir / "prior_map.npz"
        sc.prior_height_map().to_npz(map_file)
        bringup += ["-p", f"site_selector.prior_map={map_file}",
                    "-p", f"site_selector.map_out={opts.out_dir / 'floor_map.npz'}",
                    # the ephemeris the operator has: the sun the world lights the pit with
                    "-p", f"site_selector.sun_azimuth_deg={math.degrees(sc.sun_azimuth_rad)}",
                    "-p", f"site_selector.sun_elevation_deg={math.degrees(sc.sun_elevation_rad)}"]
    link = {
        "sequencer.rover_backend": "sim",
        "sequencer.loader_backend": "sim",
        "sequencer.rover_azimuth_rad": azimuth,
        "camera.rate_hz": 0.2,  # the sim render is slow (seconds per frame): one survey image is enough
        "rangefinder.seed": opts.seed,  # the SF11's noise is the run's, not the same stream in every run
        # the gates' reading is the world's truth, integrated LAUNCHER_SLACK_S behind /clock: the step
        # waits that much longer than on the launcher (config/sequencer.yaml: 1 s)
        "sequencer.timeout_measure_exit_speed_s": 1.0 + 3.0 * LAUNCHER_SLACK_S,
        "ground_link.bind_host": "127.0.0.1",
        "ground_link.bind_port": ground_port,
        "ground_link.bot_host": "127.0.0.1",
        "ground_link.bot_port": ground_sees_bot_at,
        "ground_link.download_dir": str(opts.out_dir / "downlink"),
        "ground_link.state_dir": str(opts.out_dir / "launcher_state"),
    }
    # the motor the operator loaded into the bot is the world's: the solver plans with that very file
    link["trajectory_solver.motor"] = sc.motor_file.source or sc.motor_file.name
    link["sequencer.motor"] = link["trajectory_solver.motor"]  # its retime flies the same curve
    lot_file = scenario_lot_file(sc, opts.out_dir)
    if lot_file is not None:  # a lot calibrated by its static fires: the solver's budget takes its figures
        link["trajectory_solver.motor_lot_file"] = str(lot_file)
    # the body the rover stands on (its air the solver reads from the scenario file itself)
    link["trajectory_solver.gravity_mps2"] = sc.gravity_mps2
    link["site_selector.gravity_mps2"] = sc.gravity_mps2
    for node_key, value in {**link, **opts.launcher_params}.items():
        bringup += ["-p", f"{node_key}={value}"]
    procs.start("launcher", bringup)
    opts.link_ports = (bot_sees_ground_at, bot_port)
    procs.start("bot", bot_argv(opts, 0))


def scenario_lot_file(sc: Any, out_dir: Path) -> Path | None:
    """The scenario's motor lot (its `noise:` motor keys over config/motor_lot.yaml) written as a lot
    file for the solver, or None when it is the default lot: the operator who calibrated a lot loads
    its figures into the planner, as the world draws its bots' motors from them."""
    import dataclasses

    import yaml

    from speer_common.motor_lot import default_lot
    from speer_sim.world.noise import MOTOR_KEYS

    base = default_lot()
    lot = dataclasses.replace(base, **{field: float(getattr(sc.noise, key)) for key, field in MOTOR_KEYS.items()})
    if lot == base:
        return None
    path = out_dir / "motor_lot.yaml"
    path.write_text(yaml.safe_dump(dataclasses.asdict(lot), sort_keys=True), encoding="utf-8")
    return path


def bot_argv(opts: MissionOptions, index: int) -> list[str]:
    """bot_node for the index-th bot of the run: its own store (a new computer), the run's link ports
    (link_ports: where the bot sends, where it listens)."""
    ground_port, bot_port = opts.link_ports
    argv = [executable("bot_node"), "--ros-args", "-r", "__ns:=/bot", *ros_param("use_sim_time", True)]
    argv += [
        *ros_param("link_bind_port", bot_port),
        *ros_param("link_ground_host", "127.0.0.1"),
        *ros_param("link_ground_port", ground_port),
    ]
    store = opts.out_dir / f"bot{index + 1}_store"
    if not (store / CounterState.FILE).exists():  # a new bot in the magazine: the operator provisions it
        CounterState.provision(store)
    argv += [*ros_param("store_dir", str(store)), *ros_param("scenario", opts.scenario)]
    argv += ros_param("seed", opts.seed + index)
    argv += ros_param("bot_id", index + 1)  # its own link key (auth.bot_key); the ground link switches at new_bot
    for k, v in opts.bot_backends.items():
        argv += ros_param(k, v)
    return argv


class WorldTimeScale:
    """The world's time_scale parameter set while the mission runs (asynchronously: it may be asked
    from inside a callback of the operator's executor). `set` sends only a change."""

    def __init__(self, node: Any, scale: float) -> None:
        from rcl_interfaces.srv import SetParameters

        self._type = SetParameters
        self.client = node.create_client(SetParameters, "/sim_world/set_parameters")
        self.scale = float(scale)
        self.pending: Any = None

    def set(self, scale: float) -> bool:
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue

        if float(scale) == self.scale:
            return False
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(scale))
        req = self._type.Request(parameters=[Parameter(name="time_scale", value=value)])
        self.pending = self.client.call_async(req)
        self.scale = float(scale)
        return True


def spin_for(ex: Any, seconds: float) -> None:
    """Serve the operator's node for `seconds` of wall time."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)


def reset_world(node: Any, ex: Any) -> None:
    """EVENT_RESET: the world takes a new bot into the launcher (the magazine is out of scope)."""
    from speer_msgs.msg import ActuatorEvent

    pub = node.create_publisher(ActuatorEvent, "/sim/actuator_events", 10)
    ev = ActuatorEvent(event=ActuatorEvent.EVENT_RESET)
    ev.header.stamp = node.get_clock().now().to_msg()
    deadline = time.monotonic() + 5.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    pub.publish(ev)
    spin_for(ex, 0.5)
    node.destroy_publisher(pub)


def call_service(node: Any, ex: Any, srv_type: Any, name: str, request: Any, timeout_s: float = 10.0,
                 attempts: int = 1) -> Any:
    """Call a service, waiting for it, in up to `attempts` tries of timeout_s / attempts each: a server
    that just appeared can take a request before its reply can reach us (a lost first reply), so
    calls the operator may repeat (a read, a stop) are retried."""
    cli = node.create_client(srv_type, name)
    deadline = time.monotonic() + timeout_s
    try:
        while not cli.service_is_ready():
            if time.monotonic() > deadline:
                raise MissionError(f"{name} not available")
            ex.spin_once(timeout_sec=0.05)
        for attempt in range(attempts):
            fut = cli.call_async(request)
            try_end = min(deadline, time.monotonic() + timeout_s / attempts)
            while not fut.done():
                if time.monotonic() > try_end:
                    break
                ex.spin_once(timeout_sec=0.05)
            if fut.done():
                return fut.result()
            cli.remove_pending_request(fut)
            if attempt == attempts - 1:
                raise MissionError(f"{name}: no answer within {timeout_s:g} s ({attempts} tries)")
        raise MissionError(f"{name}: no answer")
    finally:
        node.destroy_client(cli)


def new_bot_session(node: Any, ex: Any, bot_id: int) -> None:
    """The operator tells the ground link which bot is loaded now (its key, its counts start again)."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from std_srvs.srv import Trigger

    value = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=int(bot_id))
    req = SetParameters.Request(parameters=[Parameter(name="bot_id", value=value)])
    res = call_service(node, ex, SetParameters, "/launcher/ground_link_node/set_parameters", req)
    if not res.results or not res.results[0].successful:
        raise MissionError(f"ground link bot_id={bot_id} refused: {res.results[0].reason if res.results else ''}")
    call_service(node, ex, Trigger, "/launcher/ground_link_node/new_bot", Trigger.Request())


def preflight(node: Any, ex: Any) -> dict[str, Any]:
    """The sequencer's preflight as the operator reads it: go, and every failed check with its reason."""
    from speer_msgs.srv import Preflight

    res = call_service(node, ex, Preflight, "/launcher/sequencer/preflight", Preflight.Request(), 20.0, attempts=4)
    failed = {n: r for n, ok, r in zip(res.names, res.passed, res.reasons, strict=False) if not ok}
    return {"go": bool(res.go), "failed": failed, "summary": str(res.summary)}


RESTART_SEED_STEP = 7919  # a restarted launcher's sim units draw streams of their own (a prime: no overlap)


def restart_launcher(node: Any, ex: Any, procs: Processes, client: Any, timeout_s: float,
                     seed: int) -> dict[str, Any]:
    """After the launcher died: start it again on the same world, read what it finds (preflight),
    run the operator's safing (detension, wheels stop, disarm; every action attempted, each result
    kept), and read preflight again until it passes (bounded). Returns what each stage said."""
    from speer_msgs.srv import ArmBot
    from std_srvs.srv import Trigger

    # a restarted unit's noise does not repeat what it measured before the restart
    procs.relaunch("launcher", {"rangefinder.seed": seed + RESTART_SEED_STEP})
    deadline = time.monotonic() + timeout_s
    while not client.server_is_ready():
        dead = procs.dead()
        if dead or time.monotonic() > deadline:
            raise MissionError(f"the restarted launcher did not come up: {procs.tail('launcher')}")
        ex.spin_once(timeout_sec=0.1)
    # what the operator reads once every node reports (a preflight before that only says "no data yet")
    found = preflight(node, ex)
    settle_end = min(deadline, time.monotonic() + 20.0)
    while "backends_answering" in found["failed"] and time.monotonic() < settle_end:
        spin_for(ex, 0.5)
        found = preflight(node, ex)
    safing: dict[str, str] = {}
    for what, srv_type, name, req, t in (
        ("detension", Trigger, "/launcher/preload/detension", Trigger.Request(), 90.0),
        ("wheels_stop", Trigger, "/launcher/spin/stop", Trigger.Request(), 10.0),
        # the ground link answers once the bot acked or its own ack timeout passed: wait for that answer
        ("disarm", ArmBot, "/launcher/ground_link_node/arm", ArmBot.Request(arm=False, timeout_s=8.0), 60.0),
    ):
        try:
            res = call_service(node, ex, srv_type, name, req, t, attempts=1 if what == "disarm" else 2)
            ok = bool(getattr(res, "success", getattr(res, "accepted", False)))
            safing[what] = ("ok: " if ok else "FAILED: ") + str(res.message)
        except MissionError as exc:
            safing[what] = f"FAILED: {exc}"
    after = preflight(node, ex)
    while not after["go"] and time.monotonic() < deadline:
        spin_for(ex, 1.0)
        after = preflight(node, ex)
    return {"found": found, "safing": safing, "after_safing": after}
