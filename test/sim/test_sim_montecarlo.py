"""Plan-and-fly: the solver's plan lands in the independent simulator; a wrong plan does not."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from speer_common.config_files import scenario_path
from speer_common.loading import plan_loading_attitude
from speer_common.plan import BotParams, LauncherParams
from speer_launcher.cli import main
from speer_launcher.flight_dynamics import spring
from speer_launcher.flight_dynamics.solver import SolverConfig
from speer_sim.campaign import montecarlo as mc
from speer_sim.dynamics.rigid_body import quat_conj, quat_mul, quat_rotate
from speer_sim.dynamics.spin_transfer import body_rates, launch_to_terrain
from speer_sim.dynamics.spring_launch import launch
from speer_sim.world import scenario
from speer_sim.world.bot_timing import LaunchDetection
from speer_sim.world.world import SimWorld


def _quiet(n: int) -> mc.Draws:
    return mc.Draws.none(n)


def _perfect_clock(det: LaunchDetection) -> np.ndarray:
    """Through the bot's correction hook: ignite exactly the plan's time after the true tube exit
    (for the tests of plan against physics; the bot's own clock reads ~0.6 ms early, see below)."""
    assert det.firing_error_s is not None
    return -(det.exit_error_s + det.firing_error_s)


@pytest.fixture(scope="module")
def nominal() -> tuple[scenario.Scenario, list]:
    """The test pit's plan at 39 deg, the 4.37 cm stroke these plan-against-physics tests document
    (the auto angle was 39 deg until its lip margin went from 0.5 to 0.3 m; it is 32 deg now, a 4.0 cm
    stroke where the uncalibrated eta is 0.11 % slow and the knife-edge open-loop plan touches at
    0.59 m/s: the closed loop measures that speed out, test_closed_loop_mc.py)."""
    sc = scenario.load("test_pit_40m")
    r, el = mc.measure(sc, _quiet(1))
    return sc, mc.plan_all(sc, r, el, "finite", math.radians(39.0), 1)


def _bench_calibrated(sc: scenario.Scenario, lp: LauncherParams, theta: float) -> LauncherParams:
    """The solver's eta as the design calibrates it: its energy balance fit to bench strokes of the
    true launcher at the compressions this pit needs (+-1.5 mm around the nominal plan's; the
    simulated spring's friction and drag make its efficiency depend on compression,
    spring_launch.py, so a fit over the whole 3-8 cm range is 0.2 % off in speed here)."""
    r, el = mc.measure(sc, _quiet(1))
    nominal = mc.plan_all(sc, r, el, "finite", theta, 1, launcher=lp)[0]
    assert nominal is not None and nominal.feasible
    xs = np.linspace(nominal.spring_compression_m - 0.0015, nominal.spring_compression_m + 0.0015, 4)
    tr = sc.truth
    v = launch(tr.spring(), xs, theta, tr.bot.mass_kg, sc.gravity_mps2).speed_mps
    eta = spring.fit_spring_efficiency(xs.tolist(), v.tolist(), theta, sc.gravity_mps2, mc.bot_params(), lp)
    return replace(lp, spring_efficiency=eta)


def test_noiseless_plan_lands_softly(nominal) -> None:  # type: ignore[no-untyped-def]
    """Solver eta = the launcher file's 0.92, uncalibrated: the simulated spring's mean efficiency
    over the 3-8 cm bench (spring_launch.py); its friction and drag make the stroke depend on the
    compression (0.12 % fast at the 5.85 cm of the old 5 m-lip site, 0.03 % slow at the 4.37 cm of
    the rover-at-the-lip site, landing at 0.07 m/s). The plan comes to rest at the floor, a knife
    edge: a fast stroke touches before burn-out, while the side thrust still swings the velocity."""
    sc, plans = nominal
    assert plans[0].feasible
    b = mc.fly_plans(sc, plans, _quiet(1))
    assert abs(b.launch_speed_mps[0] / plans[0].launch_speed_mps - 1.0) < 0.002
    assert b.touchdown_speed_mps[0] < 0.5
    assert b.landing_error_m[0] < 0.05


@pytest.fixture(scope="module")
def calibrated() -> tuple[scenario.Scenario, np.ndarray, np.ndarray, float, LauncherParams, LauncherParams]:
    """(scenario, range, elevation, nominal angle, launcher from the config file, as bench-calibrated)."""
    sc = scenario.load("test_pit_40m")
    r, el = mc.measure(sc, _quiet(1))
    angle = mc.nominal_angle(sc)
    assert angle is not None
    lp = mc.launcher_params()
    return sc, r, el, angle, lp, _bench_calibrated(sc, lp, angle)


def test_noiseless_calibrated_plan_lands_as_predicted(calibrated) -> None:  # type: ignore[no-untyped-def]
    """With eta bench-calibrated, the noiseless flight is the plan: first contact after burn-out,
    free fall from the rest height (plus the terrain's mm under the sphere), nothing out of plane."""
    sc, r, el, angle, _lp, cal = calibrated
    plans = mc.plan_all(sc, r, el, "finite", angle, 1, launcher=cal)
    p = plans[0]
    assert p is not None and p.feasible, p
    b = mc.fly_plans(sc, plans, _quiet(1), correction=_perfect_clock)
    assert b.launch_speed_mps[0] == pytest.approx(p.launch_speed_mps, rel=3e-5)
    assert b.result.t_s[0] > p.ignition_time_s + p.burn_time_s
    assert abs(b.result.v[0, 1]) < 0.01  # out of plane: was -0.31 m/s before contact was planned
    assert abs(b.result.v[0, 0]) < 0.01
    assert b.touchdown_speed_mps[0] == pytest.approx(p.predicted_touchdown_speed_mps, abs=0.05)
    assert b.touchdown_speed_mps[0] < 0.1
    assert b.landing_error_m[0] < 0.02


def test_negative_spin_plan_flies_reversed_and_lands_as_softly(calibrated) -> None:  # type: ignore[no-untyped-def]
    """spin_direction=-1 reverses both wheels; the sim takes the spin from the wheels alone. The
    flight is then the +1 flight mirrored in the launch plane, so the floor is made smooth: on the
    rough one the mirrored contact point, 9 mm away, is 1.7 mm higher, which with a 0.4 mm rest
    height is an early contact (0.13 m/s) -- the rest height's knife edge, not the spin sense."""
    sc0, _r, _el, angle, _lp, cal = calibrated
    sc = replace(sc0, terrain_spec=replace(sc0.terrain_spec, roughness_m=0.0))
    r, el = mc.measure(sc, _quiet(1))
    flown = {}
    for direction in (1, -1):
        plans = mc.plan_all(sc, r, el, "finite", angle, 1, launcher=cal, config=SolverConfig(spin_direction=direction))
        p = plans[0]
        assert p is not None and p.feasible, p
        assert np.sign(p.spin_rate_radps) == direction
        assert np.all(np.sign(p.wheel_speeds_radps) == direction)
        q0 = plan_loading_attitude(p)
        w0, w1 = p.wheel_speeds_radps
        w_i = quat_rotate(q0, body_rates(w0, w1, 0.0, 0.0, sc.truth.bot.radius_m, sc.truth.launcher.wheel_radius_m)[0])
        a = np.array([math.cos(p.thrust_axis_rad), 0.0, math.sin(p.thrust_axis_rad)])
        assert float(w_i @ a) == pytest.approx(p.spin_rate_radps, rel=1e-9)  # spin along a, signed
        b = mc.fly_plans(sc, plans, _quiet(1), correction=_perfect_clock)
        assert abs(b.result.v[0, 1]) < 0.01
        flown[direction] = float(b.touchdown_speed_mps[0])
    assert flown[-1] < 0.1
    assert flown[-1] == pytest.approx(flown[1], abs=0.01)


@pytest.mark.parametrize(
    "bug",
    [
        lambda p: replace(p, ignition_time_s=p.ignition_time_s + 0.1),
        lambda p: replace(p, wheel_speeds_radps=(p.wheel_speeds_radps[1], p.wheel_speeds_radps[0])),
        lambda p: replace(p, cone_angle_rad=p.cone_angle_rad * 0.7),
        # 5 % short: 3.8 m/s on test_pit_40m with the rover at the lip (5 % long lands at 1.6 m/s there:
        # the auto angle is 32 deg and an early arrival costs less than a late one)
        lambda p: replace(p, stepper_target_microsteps=int(p.stepper_target_microsteps * 0.95)),
    ],
)
def test_a_solver_bug_shows_as_a_hard_landing(nominal, bug) -> None:  # type: ignore[no-untyped-def]
    sc, plans = nominal
    b = mc.fly_plans(sc, [bug(plans[0])], _quiet(1))
    assert not b.touchdown_speed_mps[0] <= 2.0


def test_monte_carlo_is_reproducible_and_reports_everything() -> None:
    a = mc.summary(mc.run("test_pit_40m", 40, seed=5, workers=1))
    b = mc.summary(mc.run("test_pit_40m", 40, seed=5, workers=1))
    assert a["touchdown_speed_mps"] == b["touchdown_speed_mps"]
    for key in (
        "runs",
        "landed_fraction",
        "soft_fraction",
        "touchdown_speed_mps",
        "landing_error_m",
        "runs_per_s",
        "baseline",
    ):
        assert key in a
    assert a["runs"] == 40
    assert 0.0 <= a["soft_fraction"] <= a["landed_fraction"] <= 1.0
    assert a["baseline"]["touchdown_speed_mps"]["p50"] > 0.0


def test_launcher_overrides_reach_planning_and_flying() -> None:
    lp = mc.launcher_params()
    fast = {"wheel_max_speed_radps": 3.0 * lp.wheel_max_speed_radps, "spring_efficiency": 0.85}
    res = mc.run("test_pit_40m", 12, seed=3, workers=1, with_baseline=False, hardware=fast)
    plans = [p for p in res.finite.plans if p is not None and p.feasible]
    assert len(plans) == 12
    cap = lp.wheel_max_speed_radps * lp.wheel_radius_m / mc.bot_params().radius_m
    assert all(abs(p.spin_rate_radps) > 1.5 * cap for p in plans)  # planned for the faster wheels
    planned = np.array([p.launch_speed_mps for p in plans])
    # flown with eta 0.85 too (a 0.92 stroke would be ~4 % fast): only the 3 % efficiency noise is left
    assert np.max(np.abs(res.finite.launch_speed_mps / planned - 1.0)) < 0.05
    assert abs(float(np.median(res.finite.launch_speed_mps / planned)) - 1.0) < 0.01


def test_cli_set_and_stop_height(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["montecarlo", "--scenario", "test_pit_40m", "--runs", "6", "--seed", "2", "--workers", "1", "--json"]
    extra = ["--no-baseline", "--set", "wheel_max_speed_radps=37.7", "--stop-height", "0.1"]
    assert main([*argv, *extra, "--max-touchdown-speed", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["launcher_overrides"] == {"wheel_max_speed_radps": 37.7}
    assert out["solver"]["stop_height_m"] == 0.1 and out["feasible_fraction"] == 1.0
    assert main([*argv, "--set", "wheel_speed=3"]) == 2
    assert "wheel_max_speed_radps" in capsys.readouterr().err
    assert main([*argv, "--set", "spring_efficiency=fast"]) == 2
    assert main([*argv, "--stop-height", "-1"]) == 2
    assert "stop_height_m" in capsys.readouterr().err
    # -1e-3 is not a negative number to argparse: speer solve's allow_negative_numbers (through
    # add_solver_options) makes it a value, refused by name rather than "expected one argument"
    assert main([*argv, "--stop-height", "-1e-3"]) == 2
    err = capsys.readouterr().err
    assert "stop_height_m: must be >= 0, got -0.001" in err and "expected one argument" not in err


def test_paper_80m_is_infeasible_with_a_d12() -> None:
    s = mc.summary(mc.run("paper_80m", 8, seed=1, workers=1))
    assert s["landed_fraction"] == 0.0
    assert s["feasible_fraction"] == 0.0
    assert any("impulse" in k or "depth" in k for k in s["infeasible_reasons"])


def test_cli_json_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "mc.png"
    rc = main(
        [
            "montecarlo",
            "--scenario",
            "test_pit_40m",
            "--runs",
            "30",
            "--seed",
            "2",
            "--workers",
            "1",
            "--json",
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["runs"] == 30 and png.stat().st_size > 10000
    assert math.isfinite(out["touchdown_speed_mps"]["p95"])
    assert main(["montecarlo", "--scenario", "no_such_pit", "--runs", "3"]) == 2


MC = ["montecarlo", "--scenario", "test_pit_40m", "--runs", "2", "--seed", "1", "--no-baseline"]


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_cli_refuses_fewer_than_one_worker(workers: str, capsys: pytest.CaptureFixture[str]) -> None:
    """0 or negative workers used to become 1 in silence: argparse refuses them (exit 2)."""
    with pytest.raises(SystemExit) as exc:
        main([*MC, "--workers", workers])
    assert exc.value.code == 2
    assert f"argument --workers: must be >= 1 (1: in-process), got {workers}" in capsys.readouterr().err


def test_cli_help_shows_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["montecarlo", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps at the terminal's width
    for words in ("runs (default 1000)", "default 2)", "(default closed)", "(default light_gate)",
                  "(default nominal)", "error (default 1.0)", "within 10 s"):
        assert words in text, words


@pytest.mark.parametrize("sensor", ["bot_imu", "light_gate"])
def test_cli_refuses_an_exit_speed_sensor_for_the_open_loop(sensor: str, capsys: pytest.CaptureFixture[str]) -> None:
    """The open loop measures no exit speed: --exit-speed there used to report exit_speed null."""
    assert main([*MC, "--workers", "1", "--loop", "open", "--exit-speed", sensor]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.count("\n") == 1
    assert cap.err.startswith(f"speer montecarlo: --exit-speed {sensor} is the closed loop's sensor")


def test_cli_refuses_a_scheduler_that_does_not_answer(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A port bound but not listening refuses every connection; Dask retries until its connect
    timeout (30 s of silence before), then the run is refused in one line with exit 2."""
    import socket
    import threading

    from speer_sim.campaign import executor

    monkeypatch.setattr(executor, "SCHEDULER_CONNECT_TIMEOUT_S", 0.5)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))  # held, never listened on: no one else can take the port meanwhile
        address = f"tcp://127.0.0.1:{sock.getsockname()[1]}"
        rc: list[int] = []
        th = threading.Thread(target=lambda: rc.append(main([*MC, "--workers", "1", "--scheduler", address])))
        th.start()
        th.join(timeout=60.0)
        if th.is_alive():
            pytest.fail(f"speer montecarlo --scheduler {address} still waiting after 60 s")
    assert rc == [2]
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.strip() == f"speer montecarlo: no Dask scheduler answered at {address} within 0.5 s"
    assert main([*MC, "--workers", "1", "--scheduler", "no-port"]) == 2
    assert "scheduler address 'no-port': missing port number" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("item", "words"),
    [
        ("wheel_max_speed_radps=-3", "launcher.wheel_max_speed_radps: must be > 0"),
        ("spring_efficiency=1.5", "launcher.spring_efficiency: must be within (0, 1]"),
        ("max_launch_angle_rad=0.1", "launch angle range"),
    ],
)
def test_cli_rejects_impossible_launcher_overrides_up_front(
    item: str, words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["montecarlo", "--scenario", "test_pit_40m", "--runs", "5", "--set", item]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_planner_and_world_fly_the_motor_the_scenario_resolved(tmp_path: Path) -> None:
    """A relative .eng is resolved against the scenario's folder once; the planner gets that very
    file, not whatever `load_motor` would find under the same name in config/motors."""
    text = (scenario.motor_dir() / "Estes_D12.eng").read_text()
    lines = [ln.replace("D12 ", "D12LOCAL ", 1) if ln.startswith("D12 ") else ln for ln in text.splitlines()]
    (tmp_path / "local.eng").write_text("\n".join(lines) + "\n")
    data = yaml.safe_load(scenario_path("test_pit_40m").read_text())
    data["motor"] = "local.eng"
    path = tmp_path / "local_pit.yaml"
    path.write_text(yaml.safe_dump(data))
    sc = scenario.load(str(path))
    assert sc.motor.name == sc.motor_file.name == "D12LOCAL"
    r, el = mc.measure(sc, _quiet(1))
    plans = mc.plan_all(sc, r, el, "finite", None, 1)
    assert plans[0] is not None and plans[0].motor == "D12LOCAL"


def test_a_solver_told_the_wrong_bot_mass_lands_hard(calibrated) -> None:  # type: ignore[no-untyped-def]
    """The world flies its own 1.0 kg bot: a plan made for 0.9 kg (a wrong config/bot.yaml) gets
    the plan's stepper target, whose stroke is slower and lower with the real mass."""
    sc, r, el, angle, _lp, cal = calibrated
    assert sc.truth.bot.mass_kg == 1.0
    flown = {}
    for mass in (1.0, 0.9):
        plans = mc.plan_all(sc, r, el, "finite", angle, 1, launcher=cal, bot=BotParams(mass_kg=mass))
        assert plans[0] is not None and plans[0].feasible and plans[0].bot_mass_kg == mass
        flown[mass] = float(mc.fly_plans(sc, plans, _quiet(1)).touchdown_speed_mps[0])
    # right mass: 0.07 m/s on a perfect clock; the bot's core fires at the sample nearest its
    # instant (within half a period, 0.3 ms), which this knife-edge plan turns into <= 0.3 m/s
    assert flown[1.0] < 0.35
    assert flown[0.9] > 2.0


def test_scenario_truth_overrides_the_hardware_the_world_flies(tmp_path: Path) -> None:
    """A scenario's truth: makes the bot heavier than config/bot.yaml says; the planner keeps the
    config's 1.0 kg, the world flies 1.08 kg and the same plan lands hard."""
    data = yaml.safe_load(scenario_path("test_pit_40m").read_text())
    data["truth"] = {"bot": {"mass_kg": 1.08}, "launcher": {"spring_efficiency": 0.9}}
    path = tmp_path / "heavy.yaml"
    path.write_text(yaml.safe_dump(data))
    heavy = scenario.load(str(path))
    assert heavy.truth.bot.mass_kg == 1.08 and heavy.truth.launcher.spring_efficiency == 0.9
    assert heavy.truth.bot.radius_m == mc.bot_params().radius_m  # untouched fields stay nominal
    nominal = scenario.load("test_pit_40m")
    r, el = mc.measure(nominal, _quiet(1))
    plans = mc.plan_all(nominal, r, el, "finite", math.radians(39.0), 1)  # as the nominal fixture
    assert plans[0] is not None and plans[0].bot_mass_kg == 1.0
    soft = mc.fly_plans(nominal, plans, _quiet(1))
    hard = mc.fly_plans(heavy, plans, _quiet(1))
    assert hard.launch_speed_mps[0] < 0.97 * soft.launch_speed_mps[0]  # 4.7 % slower
    assert soft.touchdown_speed_mps[0] < 0.5
    assert not hard.touchdown_speed_mps[0] <= 2.0


def test_release_jitter_leaves_its_phase_error(nominal) -> None:  # type: ignore[no-untyped-def]
    """The latch opening 20 ms late lets the wheels turn the bot w dt further before it leaves; the
    bot's clock starts at its own launch, so the ignition is not moved to undo that phase."""
    sc, plans = nominal
    on_time = mc.fly_plans(sc, plans, _quiet(1))
    late = mc.fly_plans(sc, plans, replace(_quiet(1), release_err_s=np.full(1, 0.02)))
    assert late.result.ignition_s[0] == on_time.result.ignition_s[0]
    rel = quat_mul(quat_conj(on_time.result.q), late.result.q)[0]
    angle = 2.0 * math.atan2(float(np.linalg.norm(rel[1:])), abs(float(rel[0])))
    w0, w1 = plans[0].wheel_speeds_radps
    w_b = body_rates(w0, w1, 0.0, 0.0, sc.truth.bot.radius_m, sc.truth.launcher.wheel_radius_m)[0]
    dt_td = float(late.result.t_s[0] - on_time.result.t_s[0])
    assert angle == pytest.approx(float(np.linalg.norm(w_b)) * (0.02 + dt_td), rel=1e-6)
    assert angle > math.radians(4.0)


def test_the_sensor_head_at_the_lip_sees_the_site_in_every_run(capsys: pytest.CaptureFixture[str]) -> None:
    """The rover parked at the lip (config/sensor_head.yaml): every run's beam reaches the site, so
    requiring line of sight changes nothing."""
    argv = ["montecarlo", "--scenario", "test_pit_40m", "--runs", "16", "--seed", "3", "--workers", "1", "--json"]
    assert main(argv) == 0
    free = json.loads(capsys.readouterr().out)
    los = free["line_of_sight"]
    assert los["nominal_blocked"] is False and los["blocked_fraction"] == 0.0 and los["required"] is False
    assert los["nominal_hit_m"] == pytest.approx(los["site_range_m"], abs=0.3)
    assert "--require-line-of-sight" in los["note"]
    assert main([*argv, "--require-line-of-sight"]) == 0
    strict = json.loads(capsys.readouterr().out)
    assert strict["line_of_sight"]["required"] is True and strict["line_of_sight"]["blocked_fraction"] == 0.0
    assert strict["landed_fraction"] == free["landed_fraction"] > 0.0
    assert strict["touchdown_speed_mps"] == free["touchdown_speed_mps"]


OLD_PIT = {"lip_distance_m": 5.0, "far_wall_distance_m": 45.0}  # test_pit_40m before the rover parked at the lip


def _with_head(tmp_path: Path, head: dict, geometry: dict | None = None, target_x: float | None = None) -> Path:
    data = yaml.safe_load(scenario_path("test_pit_40m").read_text())
    data["launcher_pose"]["sensor_head"] = head
    data["geometry"].update(geometry or {})
    if target_x is not None:
        data["target"]["x_m"] = target_x
    path = tmp_path / "head.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_sensor_at_the_tube_exit_is_blocked_and_required_line_of_sight_fails_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The geometry before the sensor head moved back (rangefinder at the tube exit, lip 5 m out): the lip
    hides the floor in every run; by default the numbers are the 'site known some other way' case,
    --require-line-of-sight fails those runs."""
    path = _with_head(tmp_path, {"position_m": [0.0, 0.0, 0.0]}, OLD_PIT, 17.0)
    argv = ["montecarlo", "--scenario", str(path), "--runs", "16", "--seed", "3", "--workers", "1", "--json"]
    assert main(argv) == 0
    free = json.loads(capsys.readouterr().out)
    los = free["line_of_sight"]
    assert los["nominal_blocked"] is True and los["blocked_fraction"] == 1.0
    assert los["nominal_hit_m"] < 10.0 < los["site_range_m"]
    assert free["landed_fraction"] > 0.0
    assert main([*argv, "--require-line-of-sight"]) == 0
    strict = json.loads(capsys.readouterr().out)
    assert strict["landed_fraction"] == strict["soft_fraction"] == 0.0
    assert strict["baseline"]["landed_fraction"] == 0.0
    assert strict["touchdown_speed_mps"] == free["touchdown_speed_mps"]  # the same flights, judged
    assert main([*argv[:-1], "--no-baseline"]) == 0
    assert "line of sight: nominal site BLOCKED" in capsys.readouterr().out


def test_a_rangefinder_on_a_mast_sees_the_site(tmp_path: Path) -> None:
    """The alternative to parking at the lip (DESIGN.md): 17.5 m above the tube exit, 5 m back from
    the lip, the line to the site clears it."""
    path = _with_head(tmp_path, {"position_m": [0.0, 0.0, 17.5]}, OLD_PIT, 17.0)
    sc = scenario.load(str(path))
    los = mc.line_of_sight(sc, mc.measure(sc, _quiet(1))[1])
    assert not los.nominal_blocked and los.nominal_hit_m == pytest.approx(los.site_range_m, abs=0.3)
    strict = mc.summary(mc.run(str(path), 12, seed=4, workers=1, with_baseline=False, require_line_of_sight=True))
    assert strict["line_of_sight"]["blocked_fraction"] == 0.0
    assert strict["landed_fraction"] > 0.0


def test_the_planner_turns_the_heads_range_and_elevation_into_the_site() -> None:
    """Noise-free, the site the planner gets from the head's range and elevation is the target."""
    sc = scenario.load("test_pit_40m")
    r, el = mc.measure(sc, _quiet(1))
    x, _y, z = sc.target_point()
    assert sc.sensor_head.launch_plane_site(float(r[0]), float(el[0])) == pytest.approx((x, z), abs=1e-9)
    plans = mc.plan_all(sc, r, el, "finite", None, 1)
    assert plans[0] is not None and plans[0].site_x_m == pytest.approx(x, abs=1e-9)


class _FlatFloor:
    """A flat floor at z0 everywhere: the same ground seen along any azimuth."""

    def __init__(self, z0: float) -> None:
        self.z0 = z0

    def floor_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.full(np.shape(x), self.z0)

    def solid(self, p: np.ndarray, radius_m: float = 0.0) -> np.ndarray:
        return np.asarray(p[..., 2] - radius_m < self.z0)

    def rock_near(self, p0: np.ndarray, p1: np.ndarray, reach_m: np.ndarray | float) -> np.ndarray:
        return np.asarray(np.minimum(p0[:, 2], p1[:, 2]) - reach_m < self.z0)


def _at_azimuth(sc: scenario.Scenario, az: float, monkeypatch: pytest.MonkeyPatch) -> scenario.Scenario:
    """sc on a flat floor, the launcher turned to az and the target turned with it."""
    z0 = sc.target_point()[2]
    monkeypatch.setattr(scenario.Scenario, "terrain", lambda self: _FlatFloor(z0))
    tx, ty = sc.target_xy
    c, s = math.cos(az), math.sin(az)
    return replace(
        sc, launcher_pose=replace(sc.launcher_pose, azimuth_rad=az), target_xy=(c * tx - s * ty, s * tx + c * ty)
    )


def test_a_plan_flies_the_same_along_any_launcher_azimuth(nominal, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    """The plan is in the launch frame: turning the launcher (and the target with it) over a flat
    floor turns the whole flight, attitude and thrust included, and changes nothing else."""
    sc0, plans = nominal
    az = math.radians(20.0)
    flat0 = _at_azimuth(sc0, 0.0, monkeypatch)
    turned = _at_azimuth(sc0, az, monkeypatch)
    b0 = mc.fly_plans(flat0, plans, _quiet(1))
    b1 = mc.fly_plans(turned, plans, _quiet(1))
    assert b0.touchdown_speed_mps[0] < 0.5 and b0.landing_error_m[0] < 0.1
    assert b1.touchdown_speed_mps[0] == pytest.approx(b0.touchdown_speed_mps[0], abs=1e-6)
    assert b1.landing_error_m[0] == pytest.approx(b0.landing_error_m[0], abs=1e-6)
    # arccos near 1 resolves 1.5e-8 rad per ulp of the cosine: the axis error agrees to that
    assert b1.spin_axis_error_rad[0] == pytest.approx(b0.spin_axis_error_rad[0], abs=3e-8)
    p0, p1 = b0.result.p[0], b1.result.p[0]
    assert math.atan2(p1[1], p1[0]) - math.atan2(p0[1], p0[0]) == pytest.approx(az, abs=1e-6)


def _world_flight(sc: scenario.Scenario, plan) -> SimWorld:  # type: ignore[no-untyped-def]
    """The plan's commands sent to the world as the launcher's sim backends would."""
    w = SimWorld(sc, seed=3)
    w.set_elevation(plan.launch_angle_rad)
    w.set_preload(float(sc.truth.compression_m(plan.stepper_target_microsteps)))
    w.set_wheels(*plan.wheel_speeds_radps)
    w.load_attitude(plan_loading_attitude(plan))
    w.release(0.1)
    assert w.release_t is not None
    w.submit("ignite", (), w.release_t + plan.ignition_time_s, now_s=w.t_s)  # applied at its stamp
    return w


def test_the_world_turns_attitude_and_thrust_with_the_azimuth(nominal, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    sc0, plans = nominal
    az = math.radians(20.0)
    w0 = _world_flight(_at_azimuth(sc0, 0.0, monkeypatch), plans[0])
    w1 = _world_flight(_at_azimuth(sc0, az, monkeypatch), plans[0])
    w0.advance(100.0)
    w1.advance(100.0)
    end0, end1 = w0.bot(), w1.bot()
    assert end0.phase == end1.phase == "landed"
    assert w0.record is not None and w1.record is not None
    assert w0.record.touchdown_v is not None and w1.record.touchdown_v is not None
    speed0, speed1 = float(np.linalg.norm(w0.record.touchdown_v)), float(np.linalg.norm(w1.record.touchdown_v))
    assert speed1 == pytest.approx(speed0, abs=1e-6)
    c, s = math.cos(az), math.sin(az)
    turned = np.array([c * end0.p[0] - s * end0.p[1], s * end0.p[0] + c * end0.p[1], end0.p[2]])
    np.testing.assert_allclose(end1.p, turned, atol=1e-6)
    # the truth's body z axis in the terrain frame is turned by the azimuth as well
    z0 = quat_rotate(end0.q[None, :], np.array([[0.0, 0.0, 1.0]]))[0]
    z1 = quat_rotate(end1.q[None, :], np.array([[0.0, 0.0, 1.0]]))[0]
    np.testing.assert_allclose(z1, [c * z0[0] - s * z0[1], s * z0[0] + c * z0[1], z0[2]], atol=1e-9)


def test_a_bot_missing_its_launch_coasts_unlit_and_fails(nominal, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    """Run 1's IMU never sees the launch: its motor must never fire (not at t = 0 either); it falls
    ballistically, counts as failed and has no landing error; run 0 flies as if alone."""
    sc, plans = nominal
    alone = mc.fly_plans(sc, plans, _quiet(1))
    real = mc.fly_cores

    def miss_run_1(*args, **kwargs):  # type: ignore[no-untyped-def]
        runs = real(*args, **kwargs)
        det = runs.detection
        det.launch_detected[1] = False
        det.exit_error_s[1] = det.stroke_measured_s[1] = np.nan
        return runs

    monkeypatch.setattr(mc, "fly_cores", miss_run_1)
    b = mc.fly_plans(sc, plans * 2, _quiet(2))
    # as if alone: the same ignition to the bit; the batched RK4 flight agrees to rounding (~1e-13)
    assert b.result.ignition_s[0] == alone.result.ignition_s[0]
    assert b.touchdown_speed_mps[0] == pytest.approx(alone.touchdown_speed_mps[0], abs=1e-9)
    assert b.landing_error_m[0] == pytest.approx(alone.landing_error_m[0], abs=1e-9)
    assert math.isnan(b.touchdown_speed_mps[1]) and math.isnan(b.landing_error_m[1])
    assert math.isnan(b.result.ignition_s[1])
    assert b.result.m[1] == sc.truth.bot.mass_kg  # no propellant burnt
    # a ballistic fall from the launch velocity: vertical speed from energy alone
    v0 = b.launch_speed_mps[1]
    theta = plans[0].launch_angle_rad
    vz = math.sqrt((v0 * math.sin(theta)) ** 2 - 2.0 * sc.gravity_mps2 * float(b.result.p[1, 2]))
    assert float(np.hypot(v0 * math.cos(theta), vz)) == pytest.approx(float(b.result.speed_mps[1]), rel=1e-6)
    run = mc.MonteCarloResult(sc.name, 2, 0, b, None, 1.0, 0.5, 0.5, mc.line_of_sight(sc, np.zeros(2)))
    s = mc.summary(run)
    assert s["no_launch_detected"] == 1
    assert s["landed_fraction"] == 0.5
    assert s["landing_error_m"]["p50"] == pytest.approx(alone.landing_error_m[0])


def test_montecarlo_and_solve_resolve_a_scenario_name_alike(capsys: pytest.CaptureFixture[str]) -> None:
    """`test_pit_40m` and `test_pit_40m.yaml` name one file for `speer montecarlo` as for
    `speer solve` (config_files.scenario_path is the only resolver)."""
    assert scenario.load("test_pit_40m.yaml").source == scenario.load("test_pit_40m").source
    assert Path(scenario.load("test_pit_40m").source) == scenario_path("test_pit_40m")
    outs = []
    for name in ("test_pit_40m", "test_pit_40m.yaml"):
        argv = ["montecarlo", "--scenario", name, "--runs", "2", "--seed", "4", "--workers", "1", "--json"]
        assert main([*argv, "--no-baseline"]) == 0, capsys.readouterr().err
        out = json.loads(capsys.readouterr().out)
        outs.append((out["scenario"], out["touchdown_speed_mps"], out["landing_error_m"]))
    assert outs[0] == outs[1] and outs[0][0] == "test_pit_40m"
    assert main(["montecarlo", "--scenario", "no_such_pit.yaml", "--runs", "2"]) == 2
    assert "no_such_pit.yaml" in capsys.readouterr().err
    with pytest.raises(scenario.ScenarioError, match="empty"):
        scenario.load(" ")


def test_the_world_compresses_the_spring_by_its_own_cable_drum(nominal) -> None:  # type: ignore[no-untyped-def]
    """Monte Carlo turns the plan's stepper target into compression with the truth's drum, stopped
    at the spring's travel. Counterfactual, through fly_plans alone: 4000 steps on a drum 0.8 x as
    fine are the 5000 steps of the nominal drum (6.25 cm both), and any target beyond the travel
    flies as the travel itself."""
    sc, plans = nominal
    p = plans[0]
    lp = sc.truth.launcher
    coarse = replace(sc, truth=sc.truth.with_launcher({"stepper_microsteps_per_m": 0.8 * lp.stepper_microsteps_per_m}))

    def flown(world: scenario.Scenario, steps: int) -> float:
        return float(mc.fly_plans(world, [replace(p, stepper_target_microsteps=steps)], _quiet(1)).launch_speed_mps[0])

    assert flown(coarse, 4000) == pytest.approx(flown(sc, 5000), rel=1e-12)
    assert flown(coarse, 4000) > 1.2 * flown(sc, 4000)  # 1.25 x the compression: about 1.25 x the speed
    travel = round(lp.max_compression_m * lp.stepper_microsteps_per_m)
    assert flown(sc, 10**9) == pytest.approx(flown(sc, travel), rel=1e-12)
    assert flown(sc, travel - 400) < flown(sc, travel)


def test_world_and_monte_carlo_leave_the_tube_with_the_loading_attitude(  # type: ignore[no-untyped-def]
    nominal, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One meaning of the loading attitude on both paths: the attitude at tube exit (spin_transfer.py),
    not at the latch opening (the world used to add w x stroke time, ~5 deg)."""
    sc0, plans = nominal
    sc = _at_azimuth(sc0, math.radians(20.0), monkeypatch)
    b = mc.fly_plans(sc, plans, _quiet(1))
    w = _world_flight(sc, plans[0])
    assert w.release_t is not None
    # in the stroke the world's bot is still turning toward it
    w.advance(w.release_t - 0.5 * w.stroke_s)
    mid = w.bot()
    w.advance(w.release_t)
    q_world = w.bot().q
    expect = quat_mul(launch_to_terrain(math.radians(20.0))[None, :], plan_loading_attitude(plans[0])[None, :])[0]
    np.testing.assert_allclose(b.exit_attitude[0], expect, atol=1e-12)  # no elevation error drawn
    # the world's tube landed off its command by the servo's repeatability, and the bot turned with it
    e = w.elevation_error_rad
    assert e != 0.0 and abs(e) < 5 * math.radians(sc.noise.launch_angle_deg)
    assert w.record is not None and w.record.launch_angle_rad == pytest.approx(plans[0].launch_angle_rad + e, abs=1e-15)
    turn = np.array([math.cos(0.5 * e), 0.0, -math.sin(0.5 * e), 0.0])
    tilted = quat_mul(launch_to_terrain(math.radians(20.0))[None, :],
                      quat_mul(turn[None, :], plan_loading_attitude(plans[0])[None, :]))[0]
    np.testing.assert_allclose(q_world, tilted, atol=1e-12)
    assert mid.phase == "loaded"
    rel = quat_mul(quat_conj(mid.q[None, :]), q_world[None, :])[0]
    turned = 2.0 * math.atan2(float(np.linalg.norm(rel[1:])), abs(float(rel[0])))
    assert turned == pytest.approx(float(np.linalg.norm(mid.w_b)) * 0.5 * w.stroke_s, rel=1e-9)
