"""Post-flight review of one mission recording (pure apart from reading it: no rclpy node).

Everything on one time axis from separation (the bot leaving the tube): the world's
/sim/launch_truth stamp in sim; else the bot's own detected exit (its flight state's stamp minus
time_since_launch_s); else the release. What the plan said (/launcher/solution), what the launcher
measured (range, exit speed, the trim in force), what the bot said (its state transitions and its
flight log), and in sim the truth (exit, ignition, thrust onset, touchdown). The recorded IMU is
replayed through the bot's flight core (in sim the world's full-rate samples, /sim/imu_samples,
armed when the bot was armed, trimmed when its ignition time moved): do the decisions and the
firing instant match what the bot did? Findings are keyed on peaks and p99, never means.
A recording cut short, or one without the topics a part needs, gives what it can and names what
is missing.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from speer_launcher.recording import Recording, stamp_s

TOPICS = {
    "/launcher/solution", "/launcher/release", "/launcher/exit_speed", "/launcher/landing_site", "/launcher/range",
    "/launcher/sequencer/status", "/bot/flight_state", "/bot/telemetry", "/bot/imu_raw", "/sim/launch_truth",
    "/sim/imu_samples", "/diagnostics",
}
STATE_NAMES = ("SAFE", "PLAN_LOADED", "ARMED", "LAUNCHED", "COAST", "BURN", "LANDED", "SCIENCE", "ABORT", "SAFED")
PHASES = ("IDLE", "SITE_SELECTED", "SOLVED", "PLAN_UPLOADED", "PRELOADING", "SPINNING", "READY", "LAUNCHED",
          "ABORTING", "SAFE")
ACCEL_FULL_SCALE_MPS2 = 16 * 9.80665
LATE_IGNITION_MS = 2.0
LINK_GAP_S = 1.0
REPLAY_MATCH_S = 2.0 / 1660.0  # the core decides on a sample: two periods of the ODR
REPLAY_IMU_SEED = 11
FEED_BLOCK = 166  # samples a step: about 0.1 s at 1660 Hz, as bot_node feeds a coasting core


@dataclass
class Finding:
    level: str  # "ok" | "warn" | "error"
    topic: str
    text: str


@dataclass
class Review:
    recording: str
    t0_source: str
    t0_s: float
    plan: dict[str, Any] = field(default_factory=dict)
    measured: dict[str, Any] = field(default_factory=dict)
    bot: dict[str, Any] = field(default_factory=dict)
    truth: dict[str, Any] = field(default_factory=dict)
    replay: dict[str, Any] = field(default_factory=dict)
    reconstruction: dict[str, Any] = field(default_factory=dict)
    steps: list[dict[str, Any]] = field(default_factory=list)
    link: dict[str, Any] = field(default_factory=dict)
    findings: list[Finding] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    series: dict[str, Any] = field(default_factory=dict)  # for the plots (times from separation)

    def to_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "series"}
        out["findings"] = [f.__dict__ for f in self.findings]
        return json.loads(json.dumps(out, default=_finite))

    @property
    def touchdown_speed_mps(self) -> float | None:
        return self.truth.get("touchdown_speed_mps")

    @property
    def ignition_error_ms(self) -> float | None:
        return self.truth.get("ignition_error_ms")


@dataclass
class Flown:
    """What the replay flew: the plan message, its fresh core, the fire sample's time and the samples."""

    sol: Any
    core: Any
    fired: float | None
    t: Any
    a: Any
    g: Any
    t0_s: float | None  # separation on the samples' clock (None: the bot's own clock, zero at its exit)


def _finite(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


def _t(st: Any) -> float:
    return float(st.sec) + 1e-9 * float(st.nanosec)


def _vec(v: Any) -> list[float]:
    return [float(v.x), float(v.y), float(v.z)]


def review(rec: Recording, bot_log: dict[str, Any] | None = None, bot_imu: Any = None) -> Review:
    """bot_log: the bot's flight log; bot_imu: (t, accel, gyro) of the samples its core flew on
    (imu_bot<id>.csv), replayed in preference to the world's samples."""
    truth_msgs = rec.get("/sim/launch_truth")
    truth = next((m for _t0, m in reversed(truth_msgs) if m.launch_count > 0), None)
    states = [(t, m) for t, m in rec.get("/bot/flight_state")]
    release = rec.last("/launcher/release")
    if truth is not None and _t(truth.separation_stamp) > 0:
        t0, src = _t(truth.separation_stamp), "the world's separation (/sim/launch_truth)"
    else:
        exits = [t - float(m.time_since_launch_s) for t, m in states if math.isfinite(m.time_since_launch_s)]
        if exits:
            t0, src = float(np.median(exits)), "the bot's detected tube exit (/bot/flight_state)"
        elif release is not None:
            t0, src = stamp_s(release, 0.0), "the release (/launcher/release): no separation recorded"
        else:
            t0, src = math.nan, "none: nothing was released"
    r = Review(rec.path, src, t0)
    if rec.cut_short:
        r.missing.append(f"recording cut short: {rec.cut_short}")
    _plan(r, rec)
    _measured(r, rec, release)
    _bot(r, states, bot_log)
    _truth(r, truth)
    _steps(r, rec)
    _link(r, rec)
    flown = _replay(r, rec, states, bot_imu, bot_log)
    _reconstruct(r, flown)
    _findings(r, rec, bot_log)
    return r


def _plan(r: Review, rec: Recording) -> None:
    sols = [m for _t0, m in rec.get("/launcher/solution") if m.feasible]
    if not sols:
        r.missing.append("no feasible plan (/launcher/solution)")
        return
    s = sols[-1]
    r.plan = {"motor": s.motor, "launch_angle_deg": math.degrees(s.launch_angle_rad),
              "launch_speed_mps": s.launch_speed_mps,
              "compression_mm": s.spring_compression_m * 1e3, "ignition_time_s": s.ignition_time_s,
              "burn_time_s": s.burn_time_s, "predicted_touchdown_speed_mps": s.predicted_touchdown_speed_mps,
              "stop_height_m": s.stop_height_m, "site_launch_frame_m": _vec(s.site), "bot_mass_kg": s.bot_mass_kg,
              "_msg": s}


def _measured(r: Review, rec: Recording, release: Any) -> None:
    ex = rec.last("/launcher/exit_speed")
    if ex is not None:
        r.measured["exit_speed"] = {"valid": bool(ex.valid), "speed_mps": ex.speed_mps, "sigma_mps": ex.sigma_mps,
                                    "source": ex.source, "reason": ex.reason}
    else:
        r.missing.append("no exit-speed reading (/launcher/exit_speed)")
    site = rec.last("/launcher/landing_site")
    if site is not None:
        r.measured["site"] = {"range_m": site.range_m, "range_sigma_m": site.range_stddev_m,
                              "elevation_deg": math.degrees(site.elevation_rad),
                              "position_launch_m": _vec(site.position)}
    if release is not None and math.isfinite(r.t0_s):
        r.measured["release_before_separation_s"] = r.t0_s - stamp_s(release, 0.0)


def _bot(r: Review, states: list[tuple[float, Any]], bot_log: dict[str, Any] | None) -> None:
    if not states:
        r.missing.append("no bot flight state (/bot/flight_state)")
    seen: list[dict[str, Any]] = []
    last = None
    for t, m in states:
        if m.state != last:
            name = STATE_NAMES[m.state] if m.state < len(STATE_NAMES) else str(m.state)
            seen.append({"t_s": t - r.t0_s, "state": name, "reason": m.transition_reason})
            last = m.state
    r.bot["transitions"] = seen
    ign = [float(m.ignition_time_s) for _t0, m in states if math.isfinite(m.ignition_time_s)]
    if ign:
        r.bot["ignition_time_in_force_s"] = ign[-1]
        if r.plan:
            r.bot["trim_ms"] = (ign[-1] - r.plan["ignition_time_s"]) * 1e3
    if bot_log is not None:
        r.bot["flight_log"] = {k: bot_log.get(k) for k in ("burn", "igniter_lead_s", "counters", "scheduled_fires")}
    else:
        r.missing.append("no bot flight log (--bot-log DIR with flight_log_bot<id>.json)")


def _truth(r: Review, truth: Any) -> None:
    if truth is None:
        r.missing.append("no world truth (/sim/launch_truth): a real flight; touchdown and ignition error need the "
                         "bot's own records")
        return
    commanded = r.bot.get("ignition_time_in_force_s", r.plan.get("ignition_time_s"))
    onset = truth.thrust_onset_time_s if truth.ignited else math.nan
    r.truth = {
        "exit_speed_mps": truth.exit_speed_mps, "spring_efficiency": truth.spring_efficiency,
        "ignited": bool(truth.ignited), "ignition_time_s": truth.ignition_time_s if truth.ignited else None,
        "thrust_onset_time_s": onset if truth.ignited else None, "igniter_delay_ms": truth.igniter_delay_s * 1e3,
        "motor_impulse_ns": truth.motor_impulse_ns, "motor_burn_time_s": truth.motor_burn_time_s,
        "landed": bool(truth.landed),
        "touchdown_time_s": _t(truth.touchdown_stamp) - r.t0_s if truth.landed else None,
        "touchdown_speed_mps": truth.touchdown_speed_mps if truth.landed else None,
        "touchdown_position_m": _vec(truth.touchdown_position_m) if truth.landed else None,
        "ignition_error_ms": (onset - commanded) * 1e3 if truth.ignited and commanded is not None else None,
    }
    if truth.landed:
        from speer_sim.campaign.truth import terrain_to_launch

        x, y, z = _vec(truth.touchdown_position_m)
        p = [*terrain_to_launch(x, y, truth.launch_azimuth_rad), z]
        r.truth["touchdown_position_launch_m"] = p
        if r.plan:
            site = r.plan["site_launch_frame_m"]
            r.truth["site_error_m"] = math.hypot(p[0] - site[0], p[1] - site[1])
    ex = r.measured.get("exit_speed") or {}
    if ex.get("valid"):
        r.truth["exit_speed_error_mps"] = ex["speed_mps"] - truth.exit_speed_mps


def _steps(r: Review, rec: Recording) -> None:
    last, t_last = None, math.nan
    for t, m in rec.get("/launcher/sequencer/status"):
        if m.phase != last:
            if last is not None:
                r.steps[-1]["duration_s"] = t - t_last
            r.steps.append({"phase": PHASES[m.phase] if m.phase < len(PHASES) else str(m.phase), "t_s": t - r.t0_s,
                            "detail": m.detail})
            last, t_last = m.phase, t
    if not r.steps:
        r.missing.append("no sequencer status (/launcher/sequencer/status)")


def _link(r: Review, rec: Recording) -> None:
    tel = rec.get("/bot/telemetry")
    if len(tel) < 2:
        r.missing.append("no bot telemetry (/bot/telemetry)")
        return
    t = np.array([x for x, _m in tel])
    after = t[t >= r.t0_s] if math.isfinite(r.t0_s) else t
    gaps = np.diff(after) if after.size > 1 else np.diff(t)
    lost = max((int(m.packets_lost) for _x, m in tel), default=0)
    r.link = {"packets": len(tel), "after_separation": int(after.size), "gap_p99_s": float(np.percentile(gaps, 99)),
              "gap_max_s": float(np.max(gaps)), "packets_lost": lost}


def _replay(r: Review, rec: Recording, states: list[tuple[float, Any]], bot_imu: Any,
            bot_log: dict[str, Any] | None) -> Flown | None:
    """The replay's core and the samples it flew on (None: nothing replayed)."""
    blocks = rec.get("/sim/imu_samples")
    sol = r.plan.get("_msg")
    if (not blocks and bot_imu is None) or sol is None:
        r.replay = {"done": False, "why": "no full-rate IMU: neither the bot's imu_bot<id>.csv (--bot-log) nor "
                    "/sim/imu_samples" if sol is not None else "no plan to replay against"}
        return None
    if bot_imu is not None:
        return _replay_bot(r, sol, bot_imu, bot_log, states)
    t = np.concatenate([np.asarray(m.t_s, dtype=float) for _x, m in blocks])

    def col(k: str) -> Any:
        return np.concatenate([np.asarray(getattr(m, k), dtype=float) for _x, m in blocks])

    a = np.column_stack([col(k) for k in ("ax", "ay", "az")])
    g = np.column_stack([col(k) for k in ("gx", "gy", "gz")])
    order = np.argsort(t, kind="stable")
    t, a, g = t[order], a[order], g[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, a, g = t[keep], a[keep], g[keep]
    # the world's samples are exact (a free fall reads 0 to the last bit, which the core calls a stuck
    # chip): measured as the sim's LSM6DSOX does, with its own seeded unit (not the bot's draw)
    from speer_sim.sensors.imu_model import ImuModel, ImuSpec
    from speer_sim.world.noise import NoiseModel

    rng = np.random.default_rng(REPLAY_IMU_SEED)
    a, g, _ac, _gc = ImuModel.draw(ImuSpec(odr_hz=1.0 / float(np.median(np.diff(t)))), NoiseModel(), rng).measure(
        a, g, rng)
    armed_at = next((x for x, m in states if m.state == 2), None)
    core, fired, trimmed = _fly(sol, t, a, g, armed_at, _trim_in_force(sol, states), None)
    bot_ign = r.truth.get("ignition_time_s")
    rep_ign = (fired - r.t0_s) if fired is not None else None
    r.replay = {"done": True, "samples": int(t.size), "source": "the world's true IMU samples (/sim/imu_samples) "
                "measured by a simulated LSM6DSOX (its own seeded bias and noise, not the bot's draw)",
                "armed": armed_at is not None, "trim_applied": trimmed,
                "final_state": core.state.name, "ignition_time_s": rep_ign, "bot_ignition_time_s": bot_ign,
                "difference_ms": (rep_ign - bot_ign) * 1e3 if rep_ign is not None and bot_ign is not None else None,
                "transitions": [{"t_s": x.t_s - r.t0_s, "state": x.new.name, "reason": x.reason} for x in core.log]}
    r.series.update(imu_t=t - r.t0_s, imu_a=np.linalg.norm(a, axis=1), imu_w=np.linalg.norm(g, axis=1))
    return Flown(sol, core, fired, t, a, g, r.t0_s)


def _replay_bot(r: Review, sol: Any, imu: Any, bot_log: dict[str, Any] | None,
                states: list[tuple[float, Any]]) -> Flown:
    """The bot's own samples (its clock) through a fresh core: armed from the start (the record
    begins 1 s before the launch pulse, armed), calibrated with the bot's own gyro bias (the record
    starts spinning); its fire against the bot's COAST -> BURN transition in its flight log (the
    same clock)."""
    t, a, g = imu
    bias = (bot_log or {}).get("gyro_bias_radps")
    bias = [float(b) for b in bias] if isinstance(bias, list) and len(bias) == 3 else None
    core, fired, trimmed = _fly(sol, t, a, g, float(t[0]) + 0.5, _trim_in_force(sol, states), bias)
    burn = next((x for x in (bot_log or {}).get("transitions", []) if x.get("to") == "BURN"), None)
    bot_fire = float(burn["t_s"]) if burn else None
    r.replay = {"done": True, "samples": int(t.size), "source": "the bot's own samples (imu_bot<id>.csv, its clock)",
                "armed": True, "trim_applied": trimmed, "final_state": core.state.name,
                "fire_bot_clock_s": fired, "bot_fire_bot_clock_s": bot_fire,
                "difference_ms": (fired - bot_fire) * 1e3 if fired is not None and bot_fire is not None else None,
                "transitions": [{"t_s": x.t_s, "state": x.new.name, "reason": x.reason} for x in core.log]}
    if math.isfinite(core.exit_t):  # the bot's clock: time from its detected exit, about separation
        r.series.update(imu_t=t - core.exit_t, imu_a=np.linalg.norm(a, axis=1), imu_w=np.linalg.norm(g, axis=1))
    return Flown(sol, core, fired, t, a, g, None)


def _reconstruct(r: Review, flown: Flown | None) -> None:
    """The flight from the replayed samples and the measured exit speed (analysis/reconstruct.py):
    touchdown speed and site error as the bot's IMU says, with 1 sigma; against the truth in sim."""
    if flown is None:
        r.reconstruction = {"done": False, "why": r.replay.get("why", "nothing replayed")}
        return
    from speer_sim.analysis import reconstruct as rc

    sol, core = flown.sol, flown.core
    ex = r.measured.get("exit_speed") or {}
    if ex.get("valid") and math.isfinite(ex.get("sigma_mps", math.nan)):
        v0, sv, src = float(ex["speed_mps"]), float(ex["sigma_mps"]), f"measured ({ex['source']})"
    else:
        v0 = float(sol.launch_speed_mps)
        sv, src = rc.SPRING_SCATTER_REL * v0, "the plan's (no valid measurement): the spring's scatter as sigma"
    from speer_common.loading import plan_loading_attitude
    from speer_launcher.mission.convert import solution_from_msg

    w, x, y, z = (float(c) for c in plan_loading_attitude(solution_from_msg(sol)))  # as the sequencer gives it
    att = (w, x, y, z)
    start = rc.Start(float(core.exit_t), v0, sv, src, float(sol.launch_angle_rad), att, float(sol.gravity_mps2),
                     np.asarray(core.gyro_bias, dtype=float), sol.atmosphere in ("", "none"), flown.fired,
                     float(sol.burn_time_s))
    try:
        flight = rc.reconstruct(start, flown.t, flown.a, flown.g)
    except rc.ReconstructionError as exc:
        r.reconstruction = {"done": False, "why": str(exc)}
        return
    shift = (start.exit_t_s - flown.t0_s) if flown.t0_s is not None else 0.0
    out: dict[str, Any] = {"done": True, "exit_speed_mps": v0, "exit_speed_sigma_mps": sv,
                           "exit_speed_source": src, "notes": flight.notes,
                           "time_axis": "from separation" if flown.t0_s is not None else
                           "from the bot's detected tube exit (its clock)"}
    r.series.update(recon_x=flight.position_m[:, 0], recon_z=flight.position_m[:, 2])
    j = flight.touchdown_index
    if j is None:
        out.update(touchdown=False, last_position_m=flight.position_m[-1].tolist())
        r.reconstruction = out
        return
    p, v = flight.position_m[j], flight.velocity_mps[j]
    sig_p, sig_v = rc.touchdown_sigma(start, flight)
    site = np.array(r.plan["site_launch_frame_m"])
    err = p[:2] - site[:2]
    out.update(touchdown=True, touchdown_time_s=float(flight.t_s[j]) + shift,
               touchdown_speed_mps=float(np.linalg.norm(v)), touchdown_speed_sigma_mps=sig_v,
               touchdown_velocity_mps=v.tolist(), touchdown_position_m=p.tolist(),
               touchdown_position_sigma_m=sig_p.tolist(), site_error_m=float(np.hypot(*err)),
               site_error_xy_m=err.tolist(), site_error_sigma_m=float(np.hypot(sig_p[0], sig_p[1])))
    true_p = r.truth.get("touchdown_position_launch_m")
    if true_p is not None:
        out["position_error_vs_truth_m"] = float(np.linalg.norm(p - np.array(true_p)))
        out["speed_error_vs_truth_mps"] = out["touchdown_speed_mps"] - r.truth["touchdown_speed_mps"]
    r.reconstruction = out


def _trim_in_force(sol: Any, states: list[tuple[float, Any]]) -> float | None:
    """The ignition time the bot last held in COAST, when a trim moved it off the plan's."""
    held = [float(m.ignition_time_s) for _x, m in states if m.state == 4 and math.isfinite(m.ignition_time_s)]
    return held[-1] if held and abs(held[-1] - float(sol.ignition_time_s)) > 1e-9 else None


def _fly(sol: Any, t: Any, a: Any, g: Any, arm_at_s: float | None, trim_ignition_s: float | None,
         gyro_bias: list[float] | None) -> tuple[Any, float | None, bool]:
    """A fresh flight core on the plan, fed the samples as bot_node feeds them: armed at arm_at_s
    (never, if None), the trim applied once it is in COAST, as the bot took it. (core, fire sample's
    time, trim applied)."""
    from speer_bot.flight.core import CoreConfig, FlightCore
    from speer_common.ignition_plan import from_solution
    from speer_launcher.mission.convert import solution_from_msg

    plan = from_solution(solution_from_msg(sol), 1)
    core = FlightCore(CoreConfig(odr_hz=1.0 / float(np.median(np.diff(t)))))
    core.load_plan(plan)
    if gyro_bias is not None:
        core.gyro_bias = np.array(gyro_bias)
    k, fired = 0, None
    if arm_at_s is not None:
        k = int(np.searchsorted(t, arm_at_s))
        fired = _feed(core, t[:k], a[:k], g[:k])
        core.arm(plan.plan_id)
    trimmed = False
    if trim_ignition_s is not None:
        while k < t.size and core.state.name != "COAST":
            fired = _feed(core, t[k:k + FEED_BLOCK], a[k:k + FEED_BLOCK], g[k:k + FEED_BLOCK]) or fired
            k += FEED_BLOCK
        trimmed = core.trim(plan.plan_id, trim_ignition_s, trim_ignition_s - plan.ignition_time_s).accepted
    fired = _feed(core, t[k:], a[k:], g[k:]) or fired
    return core, fired, trimmed


def _feed(core: Any, t: Any, a: Any, g: Any) -> float | None:
    from speer_bot.flight.core import ImuBlockError

    fired = None
    for i in range(0, t.size, FEED_BLOCK):
        try:
            res = core.step(t[i:i + FEED_BLOCK], a[i:i + FEED_BLOCK], g[i:i + FEED_BLOCK])
        except ImuBlockError:
            continue
        if res.ignition is not None:
            fired = float(res.ignition.t_s)
    return fired


def _findings(r: Review, rec: Recording, bot_log: dict[str, Any] | None) -> None:
    f = r.findings
    ign = r.truth.get("ignition_error_ms")
    if ign is not None:
        f.append(Finding("warn" if abs(ign) > LATE_IGNITION_MS else "ok", "ignition",
                         f"thrust onset {ign:+.2f} ms from the commanded ignition time "
                         f"(limit {LATE_IGNITION_MS:g} ms)"))
    td = r.truth.get("touchdown_speed_mps")
    if td is not None:
        f.append(Finding(_touchdown_level(td), "touchdown", f"touchdown {td:.2f} m/s (landed <= 2, soft < 1)"))
    elif r.truth and not r.truth.get("landed"):
        f.append(Finding("error", "touchdown", "the bot never touched down in the recording"))
    raw = rec.get("/bot/imu_raw")
    if raw:
        acc = np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z] for _x, m in raw])
        clipped = int(np.sum(np.any(np.abs(acc) >= 0.99 * ACCEL_FULL_SCALE_MPS2, axis=1)))
        core_clipped = ((bot_log or {}).get("counters") or {}).get("clipped_samples")
        n = core_clipped if core_clipped is not None else clipped
        f.append(Finding("warn" if n else "ok", "imu", f"{n} accelerometer samples at full scale "
                         f"({'the core' if core_clipped is not None else 'the 50 Hz stream'}; peak "
                         f"{float(np.max(np.abs(acc))):.0f} m/s^2)"))
        r.series["raw_t"] = np.array([x for x, _m in raw]) - r.t0_s
        r.series["raw_a"] = np.linalg.norm(acc, axis=1)
    if r.link:
        bad = r.link["gap_max_s"] > LINK_GAP_S
        f.append(Finding("warn" if bad else "ok", "link", f"telemetry gap p99 {r.link['gap_p99_s'] * 1e3:.0f} ms, max "
                         f"{r.link['gap_max_s']:.2f} s after separation; {r.link['packets_lost']} packets lost "
                         "before repair"))
    trim = r.bot.get("trim_ms")
    if trim is not None:
        from speer_common.trim import TrimPolicy

        lim = TrimPolicy().max_abs_trim_s * 1e3
        f.append(Finding("warn" if abs(trim) > 0.5 * lim else "ok", "trim", f"trim {trim:+.2f} ms (limit {lim:g} ms)"))
    diff = r.replay.get("difference_ms")
    if diff is not None:
        f.append(Finding("warn" if abs(diff) > REPLAY_MATCH_S * 1e3 else "ok", "replay",
                         f"the core replayed on the recorded IMU fires {diff:+.2f} ms from the bot's ignition"))
    rc = r.reconstruction
    if rc.get("touchdown"):
        v, sv = rc["touchdown_speed_mps"], rc["touchdown_speed_sigma_mps"]
        text = (f"the IMU says touchdown {v:.2f} +- {sv:.2f} m/s, {rc['site_error_m']:.2f} +- "
                f"{rc['site_error_sigma_m']:.2f} m from the plan's target")
        level = _touchdown_level(v)
        if "position_error_vs_truth_m" in rc:
            sig = float(np.linalg.norm(rc["touchdown_position_sigma_m"]))
            off = rc["position_error_vs_truth_m"] > 3 * sig or abs(rc["speed_error_vs_truth_mps"]) > 3 * sv
            text += (f" (the truth: {rc['position_error_vs_truth_m']:.2f} m and "
                     f"{rc['speed_error_vs_truth_mps']:+.3f} m/s away{', beyond 3 sigma' if off else ''})")
            level = "warn" if off and level == "ok" else level
        f.append(Finding(level, "reconstruction", text))
    elif rc.get("done"):
        f.append(Finding("warn", "reconstruction", "the IMU shows no touchdown: the samples end in flight"))
    elif r.replay.get("done"):
        f.append(Finding("warn", "reconstruction", f"no reconstruction: {rc.get('why')}"))
    errors = sorted({s.name for _x, m in rec.get("/diagnostics") for s in m.status if s.level == 2})
    if errors:
        f.append(Finding("warn", "diagnostics", f"ERROR on /diagnostics from {', '.join(errors[:8])}"))


def _touchdown_level(speed_mps: float) -> str:
    """A touchdown graded as the mission report counts it: landed <= 2 m/s, soft < 1 m/s."""
    return "error" if speed_mps > 2.0 else "warn" if speed_mps > 1.0 else "ok"


def load_bot_imu(directory: str | Path | None) -> Any:
    """(t, accel, gyro) of the bot's imu_bot<id>.csv in the downlink folder, or None."""
    if directory is None:
        return None
    logs = sorted(Path(directory).glob("imu_bot*.csv"))
    if not logs or logs[0].stat().st_size > 64 * 1024 * 1024:
        return None
    from speer_common.link.files import RECEIVED_MANIFEST, whole_files

    if (Path(directory) / RECEIVED_MANIFEST).is_file() and logs[0].name not in whole_files(Path(directory)):
        return None  # still arriving (or cut): the world's samples, where there are any, are replayed instead
    from speer_bot.flight.imu_csv import ImuLogError, read_csv

    try:
        return read_csv(logs[0])
    except ImuLogError:
        return None


def load_bot_log(directory: str | Path | None) -> dict[str, Any] | None:
    if directory is None:
        return None
    logs = sorted(Path(directory).glob("flight_log_bot*.json"))
    if not logs:
        return None
    try:
        data = json.loads(logs[0].read_text()[:5_000_000])
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None
