"""Run one simulated mission: the world, the launcher graph and the bot as separate processes on a
ROS domain of their own, the `launch_bot` action driven to its end, every topic recorded to MCAP.
By concern: processes.py (the children and their logs), graph.py (what runs, on which ports),
truth.py (what the world says happened), drills.py (the operator's fault drills); this module is
the operator's sequence and the report.

Processes (as on the real system, where the bot is another computer): `sim_world_node` (publishes
/clock in lockstep, time_scale sim seconds per wall second: 1 by default), `bringup --use-sim-time`
(the launcher graph composed in one process, sim backends), `bot_node` (its own process, talking
to the launcher only over the link). This process is the operator: it sends the goal, prints the
feedback as progress on stderr, records, and collects the world's truth for the report. Fault
drills (abort_at, link_outage_at) are the operator's: a cancel, or a relay cut in the bot link.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from speer_common.recording import McapRecorder, RecordingError
from speer_common.ros_env import isolate
from speer_sim.campaign.drills import Drills
from speer_sim.campaign.graph import (
    NO_FLIGHT_S,
    WorldTimeScale,
    bot_argv,
    call_service,
    new_bot_session,
    reset_world,
    restart_launcher,
    start_graph,
)
from speer_sim.campaign.processes import MissionError, Processes
from speer_sim.campaign.truth import TruthCollector

# The sim renders a bot's camera in wall time (~0.6 s a frame at 160 x 120, 2-5 s at 320 x 240 on a
# shared core): at 1x a scout gets 2-3 frames of its 7 s coast, where a Pi camera gives 30 a second.
# --descent-time-scale slows the world's clock from the arm to the touchdown so that the bot's
# camera rate (flight_camera_hz) is the one configured, not the renderer's; every node runs on sim
# time, so nothing else changes. Off by default: it costs ~5x the flight's wall time, and the map
# gains nothing from the extra frames until the poses are better (README, "Beyond the lip").
WHEELS_TURNING_RADPS = 1.0  # a kill during the spin-up waits for wheels turning this fast (the spin node's rest is 0.3)


@dataclass
class MissionOptions:
    scenario: str = "test_pit_40m"
    seed: int = 1
    time_scale: float = 1.0
    out_dir: Path = Path("sim_out")
    backends: dict[str, str] = field(default_factory=dict)
    bot_backends: dict[str, str] = field(default_factory=dict)
    world_params: dict[str, Any] = field(default_factory=dict)
    bringup_config: str = ""
    launcher_params: dict[str, Any] = field(default_factory=dict)  # "node.key" -> value
    live: bool = False
    live_port: int = 8765
    start_timeout_s: float = 60.0  # wall s for the graph to come up
    mission_timeout_s: float = 600.0  # wall s for the whole action
    settle_s: float = 3.0  # sim s after the outcome for telemetry to finish
    bots: int = 1  # a campaign: bots launched one after another to distinct sites
    exclude_site_ids: list[int] = field(default_factory=list)
    progress: TextIO | None = None
    faults: dict[str, Any] = field(default_factory=dict)
    link_ports: tuple[int, int] = (0, 0)  # (ground, bot) UDP ports, chosen at start
    abort_at: str = ""  # the operator cancels the goal once this step has run abort_delay_s
    link_outage_at: str = ""  # the link (relayed) goes down both ways once this step has run abort_delay_s
    launcher_kill_at: str = ""  # SIGKILL to the launcher once this step has run abort_delay_s, then restart
    abort_delay_s: float = 1.0  # sim s into the step
    relay: Any = None  # the UdpRelay between the bot and the launcher, when a link fault is asked for
    descent_time_scale: float | None = None  # sim s per wall s from the arm to the touchdown (None: time_scale)




def _flight_log(download_dir: Path, bot_id: int) -> dict[str, Any] | None:
    """The bot's flight log as the ground link received it (CFDP into download_dir), or None."""
    from speer_bot.nodes.bot_node import flight_log_name

    path = download_dir / flight_log_name(bot_id)
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


IMU_LOG_WAIT_S = 20.0  # wall s for the bot's imu_bot<id>.csv (~1.2 MB over the CFDP downlink) after the flight


def _wait_for_imu_log(ex: Any, download_dir: Path, bot_id: int, progress: Any, wall0: float) -> bool:
    """Spin until the bot's IMU record has come down (bounded): the post-flight review replays it."""
    from speer_bot.nodes.bot_node import flight_imu_name
    from speer_common.link.files import whole_files

    path = download_dir / flight_imu_name(bot_id)
    end = time.monotonic() + IMU_LOG_WAIT_S
    while time.monotonic() < end:
        if path.name in whole_files(download_dir):  # whole: CFDP writes the file in place while it arrives
            print(f"[sim] {time.monotonic() - wall0:6.1f} s  bot {bot_id}'s IMU record down "
                  f"({path.stat().st_size / 1e6:.1f} MB)", file=progress, flush=True)
            return True
        ex.spin_once(timeout_sec=0.05)
    print(f"[sim] {time.monotonic() - wall0:6.1f} s  bot {bot_id}'s IMU record not down after "
          f"{IMU_LOG_WAIT_S:g} s", file=progress, flush=True)
    return False


def run_mission(opts: MissionOptions) -> dict[str, Any]:
    """Run the mission end to end and return the report (also written to out_dir/report.json)."""
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from speer_msgs.action import LaunchBot
    from std_srvs.srv import Trigger

    from speer_common.ros_recorder import TopicRecorder
    from speer_sim.campaign import mission_report, scout_step

    out = opts.out_dir
    try:
        (out / "logs").mkdir(parents=True, exist_ok=True)
        recorder = McapRecorder(out / "mission.mcap")
    except (OSError, RecordingError) as exc:
        raise MissionError(f"cannot write to {out}: {exc}") from exc
    progress = opts.progress or sys.stderr
    domain = isolate()
    procs = Processes(out / "logs")
    wall0 = time.monotonic()
    rclpy.init(args=[])
    node = Node("mission_operator", parameter_overrides=[Parameter("use_sim_time", value=True)])
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    from speer_sim.world import scenario as scenario_mod

    sc = scenario_mod.load(opts.scenario)
    truth = TruthCollector(node, sc.launcher_pose.azimuth_rad)
    scouting = sc.prior_map is not None  # beyond the lip: each bot's frames into the selector's map
    topic_rec = TopicRecorder(node, recorder)
    live = None
    results: list[tuple[dict[str, Any], dict[str, Any]]] = []
    try:
        if opts.live:
            from speer_sim.campaign.live_view import LiveView

            live = LiveView(node, opts.live_port)
            print(f"[sim] live view: connect Foxglove to ws://127.0.0.1:{opts.live_port}", file=progress, flush=True)
        descent_scale = opts.descent_time_scale or opts.time_scale
        start_graph(opts, procs)
        clock = WorldTimeScale(node, opts.time_scale)
        print(
            f"[sim] domain {domain}: sim_world, launcher (composed), bot started; logs in {out / 'logs'}",
            file=progress,
            flush=True,
        )
        client = ActionClient(node, LaunchBot, "/launcher/sequencer/launch_bot")
        deadline = time.monotonic() + opts.start_timeout_s
        while not client.server_is_ready():
            dead = procs.dead()
            if dead:
                name = next(iter(dead))
                raise MissionError(f"{name} exited with status {dead[name]} at start: {procs.tail(name)}")
            if time.monotonic() > deadline:
                raise MissionError(
                    f"the launcher graph did not come up within {opts.start_timeout_s:.0f} s "
                    f"(no /launcher/sequencer/launch_bot); see {out / 'logs'}"
                )
            ex.spin_once(timeout_sec=0.1)
            truth.attach_launch_truth()
        # the survey image: the site selector has nothing to choose from before the first frame
        _spin_until(
            ex, lambda: truth.camera_frames > 0, opts.start_timeout_s * 2, "the camera's first image", procs, truth
        )
        print(f"[sim] {time.monotonic() - wall0:6.1f} s  the camera's first image", file=progress, flush=True)

        drills = Drills({"operator_abort": opts.abort_at, "link_outage": opts.link_outage_at,
                         "launcher_kill": opts.launcher_kill_at}, opts.abort_delay_s)
        if opts.launcher_kill_at == "spin_up":  # the drill is a brown-out with the wheels at speed
            drills.ready["launcher_kill"] = lambda: max(abs(w) for w in truth.wheels_radps) > WHEELS_TURNING_RADPS
        killed: list[str] = []
        restarts: list[dict[str, Any]] = []

        def now_sim() -> float:
            return float(node.get_clock().now().nanoseconds * 1e-9)

        def on_feedback(fb: Any) -> None:
            f = fb.feedback
            if f.detail == "started":
                drills.step_started(f.step, now_sim())
                if f.step == "arm" and clock.set(descent_scale):
                    print(f"[sim] {time.monotonic() - wall0:6.1f} s  the world at {descent_scale:g}x until the "
                          "touchdown (the bot camera's frames are rendered in wall time)", file=progress, flush=True)
            print(
                f"[sim] {time.monotonic() - wall0:6.1f} s  {f.step_index + 1:2d}/{f.step_count} {f.step}: {f.detail}",
                file=progress,
                flush=True,
            )

        used_sites = list(opts.exclude_site_ids)
        for bot_index in range(opts.bots):
            if bot_index > 0:
                # the next bot from the magazine: a new bot computer in the loaded world
                print(f"[sim] bot {bot_index + 1}/{opts.bots}: loading the next bot", file=progress, flush=True)
                procs.end("bot")  # the landed bot is out of radio range of the new session: silent
                # the stepper back at zero before the next bot goes in (the spring let go at the
                # release, the nut is still where it loaded it): preflight refuses it otherwise
                res = call_service(node, ex, Trigger, "/launcher/preload/detension", Trigger.Request(), 90.0)
                print(f"[sim] detension before the next bot: {res.message}", file=progress, flush=True)
                reset_world(node, ex)
                new_bot_session(node, ex, bot_id=bot_index + 1)
                procs.start("bot", bot_argv(opts, bot_index))
                truth.new_launch()
            while True:  # once more after a launcher restart: the bot is still in the tube
                goal = LaunchBot.Goal()
                goal.exclude_site_ids = used_sites
                send = client.send_goal_async(goal, feedback_callback=on_feedback)
                _spin_until(ex, send.done, opts.mission_timeout_s, "the sequencer to accept the goal", procs, truth)
                handle = send.result()
                if not handle.accepted:
                    raise MissionError("the sequencer rejected the launch_bot goal (another mission running?)")
                res_future = handle.get_result_async()

                def inject(handle: Any = handle) -> None:
                    for drill, t_fire in drills.due(now_sim()):
                        print(f"[sim] injected: {drill.replace('_', ' ')} at {t_fire:.2f} s", file=progress, flush=True)
                        if drill == "operator_abort":
                            handle.cancel_goal_async()
                        elif drill == "link_outage" and opts.relay is not None:
                            opts.relay.faults.outage = True
                        elif drill == "launcher_kill":
                            status = procs.kill("launcher")
                            w = truth.wheels_radps
                            killed.append(f"launcher killed (status {status}) at {now_sim():.2f} s "
                                          f"(due {t_fire:.2f} s), wheels {w[0]:.1f}, {w[1]:.1f} rad/s")

                def finished(res_future: Any = res_future) -> bool:  # or the launcher died under it
                    return bool(res_future.done()) or len(restarts) < len(killed)

                _spin_until(ex, finished, opts.mission_timeout_s, "the mission to finish", procs, truth,
                            on_spin=inject)
                if res_future.done():
                    break
                print("[sim] restarting the launcher on the same world", file=progress, flush=True)
                frames = truth.camera_frames
                restarts.append(restart_launcher(node, ex, procs, client, opts.start_timeout_s * 2, opts.seed))
                print(f"[sim] after restart: {restarts[-1]}", file=progress, flush=True)
                _spin_until(ex, lambda frames=frames: truth.camera_frames > frames, opts.start_timeout_s * 2,
                            "the restarted camera's first image", procs, truth)
            result = res_future.result().result
            result_dict = {
                "outcome": result.outcome,
                "failed_step": result.failed_step,
                "message": result.message,
                "success": result.success,
            }
            try:
                result_dict["record"] = json.loads(result.record_json) if result.record_json else {}
            except json.JSONDecodeError:
                result_dict["record"] = {}
            if result_dict["record"].get("released"):
                # let the world finish the flight (sim time); the landing is in the world's launch truth
                t_now = node.get_clock().now().nanoseconds * 1e-9
                t_end, t_no_flight = t_now + opts.settle_s, t_now + NO_FLIGHT_S

                def flown(t_end: float = t_end, t_no_flight: float = t_no_flight) -> bool:
                    now = node.get_clock().now().nanoseconds * 1e-9
                    if truth.phase in ("", "loaded") and now >= t_no_flight:
                        return True  # the world never launched it (a refused release): nothing to wait for
                    return bool(truth.touchdown) and now >= t_end

                _spin_until(
                    ex,
                    flown,
                    opts.mission_timeout_s,
                    "touchdown truth",
                    procs,
                    truth,
                    fail=False,
                )
            if clock.set(opts.time_scale):
                print(f"[sim] {time.monotonic() - wall0:6.1f} s  the world back at {opts.time_scale:g}x",
                      file=progress, flush=True)
            if result_dict["record"].get("released"):  # the samples the bot flew on follow its log down
                _wait_for_imu_log(ex, out / "downlink" / f"bot{bot_index + 1}", bot_index + 1, progress, wall0)
            site_id = int(((result_dict["record"].get("site") or {}).get("site_id")) or 0)
            if site_id:
                used_sites.append(site_id)
            result_dict["injected"] = list(drills.fired)
            if restarts:
                result_dict["restarts"] = restarts
                result_dict["kills"] = list(killed)
            if scouting:  # this bot's descent into the map the next bots are chosen from
                frames_dir = out / "downlink" / f"bot{bot_index + 1}"  # the ground link keeps each bot's apart
                n = scout_step.wait_for_frames(lambda t: ex.spin_once(timeout_sec=t), frames_dir, bot_index + 1)
                result_dict["map_update"] = scout_step.update_map(node, ex, result_dict["record"], bot_index + 1,
                                                                  frames_dir)
                print(f"[sim] map from bot {bot_index + 1}'s {n} frames: {result_dict['map_update']['message']}",
                      file=progress, flush=True)
            results.append((result_dict, truth.snapshot()))
        if any((rd.get("record") or {}).get("released") for rd, _ in results) and "launcher" in procs.procs:
            # the nut back at zero while the graph still spins, as the operator does after a flight:
            # the preload node's own back-off at its shutdown steps the sim Tic on sim time, which
            # stops with its executor, so it waited out its 10 s bound and the launcher was killed
            try:
                res = call_service(node, ex, Trigger, "/launcher/preload/detension", Trigger.Request(), 60.0)
                print(f"[sim] {time.monotonic() - wall0:6.1f} s  detension after the flight: {res.message}",
                      file=progress, flush=True)
            except MissionError as exc:
                print(f"[sim] detension after the flight not done: {exc}", file=progress, flush=True)
    finally:
        topic_rec.stop()
        recorder.close()
        if live is not None:
            live.stop()
        cpu = procs.cpu()  # what each process cost, before the stop's safing and teardown
        t_stop = time.monotonic()
        procs.stop()
        each = ", ".join(f"{n} {'killed' if t == float('inf') else f'{t:g} s'}" for n, t in procs.stop_s.items())
        print(f"[sim] {time.monotonic() - wall0:6.1f} s  the graph stopped in {time.monotonic() - t_stop:.1f} s "
              f"({each})", file=progress, flush=True)
        if opts.relay is not None:
            opts.relay.close()
        ex.shutdown(timeout_sec=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
    files = {
        "recording": str(out / "mission.mcap"),
        "report": str(out / "report.json"),
        "plot": str(out / "trajectory.png"),
        "logs": str(out / "logs"),
    }
    if truth.save_overlay(out / "site_overlay.png"):
        files["site_overlay"] = str(out / "site_overlay.png")
    reports = []
    for k, (result_dict, snap) in enumerate(results):
        bot_files = dict(files)
        if k > 0:
            bot_files["plot"] = str(out / f"trajectory_bot{k + 1}.png")
        truth_d: dict[str, Any] = {
            "launch": snap["launch"],
            "touchdown": snap["touchdown"],
            "telemetry_complete": _telemetry_complete(result_dict),
        }
        flight_log = _flight_log(out / "downlink" / f"bot{k + 1}", k + 1)
        rep = mission_report.build_report(result_dict, truth_d, bot_files, flight_log)
        mission_report.plot_trajectory(
            Path(bot_files["plot"]), snap["trajectory"], rep.get("site") or {}, rep.get("plan") or {}
        )
        reports.append(rep)
    if not reports:
        raise MissionError("no mission result")
    rep = dict(reports[0])
    if len(reports) > 1:
        rep["campaign"] = reports
        rep["sites"] = [r.get("site", {}).get("site_id") for r in reports]
    if scouting:
        updates = [rd.get("map_update") or {} for rd, _ in results]
        files_ = [u.get("map_file", "") for u in updates if u.get("map_file")]
        sites = [scout_step.terrain_xy(rd["record"].get("site") or {}, float(rd["record"].get("heading_rad") or 0.0))
                 for rd, _ in results if (rd.get("record") or {}).get("site")]
        rep["map"] = {"updates": updates, "truth": scout_step.map_truth(files_[-1] if files_ else "", opts.scenario,
                                                                        sites)}
    rep["wall_time_s"] = round(time.monotonic() - wall0, 2)
    print(f"[sim] {rep['wall_time_s']:6.1f} s  report and plots written", file=progress, flush=True)
    rep["recorded_topics"] = dict(sorted(recorder.counts.items()))
    rep["cpu"] = cpu
    (out / "report.json").write_text(json.dumps(rep, indent=2, default=str))
    return rep


def _telemetry_complete(result: dict[str, Any]) -> bool:
    track = (result.get("record") or {}).get("track") or {}
    return bool(track) and bool(track.get("telemetry_complete", track.get("packets_lost", 1) == 0))


def _spin_until(
    ex: Any,
    done: Any,
    timeout_s: float,
    what: str,
    procs: Processes,
    truth: TruthCollector,
    fail: bool = True,
    on_spin: Any = None,
) -> None:
    deadline = time.monotonic() + timeout_s
    while not done():
        if on_spin is not None:
            on_spin()
        dead = procs.dead()
        if dead:
            name = next(iter(dead))
            raise MissionError(f"{name} exited with status {dead[name]} while waiting for {what}: {procs.tail(name)}")
        if time.monotonic() > deadline:
            if fail:
                raise MissionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
            return
        ex.spin_once(timeout_sec=0.05)
        truth.attach_launch_truth()
