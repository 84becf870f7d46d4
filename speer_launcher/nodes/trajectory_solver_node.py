"""`trajectory_solver_node` (node name `trajectory_solver`; namespace /launcher in the mission).

ROS interface:
- service `solve` (speer_msgs/SolveLaunch): site (LandingSite), `auto_angle` (bool, default true:
  the solver picks the angle), `launch_angle_rad` (rad, the fixed angle when auto_angle is false;
  must be 0 when it is true), `model` ("" = the `model` parameter), `commit` (bool, default false).
  Response: `success` (feasible plan), `message` ("ok ...", "infeasible: <reason> ...", or "input
  error: ..."), `committed`, `solution` (LaunchSolution, stamped, frame `launcher`).
  A default-constructed request is a what-if at the automatic angle.
- topic `solution` (speer_msgs/LaunchSolution, latched: transient local, reliable, depth 1): the
  plan committed for launch, and nothing else. Only a `solve` request with commit true whose plan
  is feasible replaces it; what-if answers, infeasible plans and input errors never do, so aim,
  preload and spin (which read it) only ever see a plan someone committed.
- topic `landing_site` (speer_msgs/LandingSite, in): each site is solved as a what-if with the
  angle parameters (`auto_angle`, `launch_angle_rad`) and the answer published on `preview`
  (speer_msgs/LaunchSolution, volatile, depth 10); it never reaches `solution`.
- `/diagnostics`: solves, refusals, input errors, commits.
- parameters: SPECS below (config/solver.yaml; ranges checked at start and on set).

A thin rclpy shell over speer_launcher.flight_dynamics.solver: parameters pick the model, motor,
gravity, the launcher and bot files and the pit, which comes from a scenario YAML's `geometry:`
section when `scenario` is set, else from the lip/floor/far-wall parameters. The solver does not
transform: a site must be in the `launcher` frame (origin at the tube exit, x along the launcher's
azimuth toward the pit, y left, z up; an empty frame_id means that frame), any other frame is
refused as an input error naming it, and solutions are always stamped `launcher`. The solver plans
in the launch plane (x-z) only: a site off it, by position.y or by azimuth_rad (0 is the
launcher's azimuth), more than `max_out_of_plane_m` is refused with the numbers, never flattened.
`ignition_time_s` in every plan counts from separation (the bot leaving the tube).

Stop height (finite model, `error_budget` true by default): a feasible plan is solved again at its
angle (with an auto angle, at every angle if that one cannot afford the margin) with the burn ending
confidence x the 1-sigma burn-end height error above the floor
(flight_dynamics/margin.py: the closed loop's timing `budget_timing_sigma_s`, the site's range and
elevation spread, never below `budget_range_sigma_m` / `budget_elevation_sigma_rad`, and with
`budget_motor_lot` the motor lot's scatter and igniter spread of config/motor_lot.yaml), never below
`stop_height_m`; `robust_stop` picks the height that lands the most for that budget instead. The plan
reports it as `stop_height_m` with its predicted touchdown speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from speer_msgs.msg import LandingSite
from speer_msgs.msg import LaunchSolution as LaunchSolutionMsg
from speer_msgs.srv import SolveLaunch

from speer_common.composed_executor import run_in_thread
from speer_common.config_files import load_bot, load_launcher, load_scenario_geometry, scenario_path
from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.errors import StartupError
from speer_common.motor import Motor, load_motor
from speer_common.motor_lot import default_lot
from speer_common.motor_lot import load as load_motor_lot
from speer_common.node_main import run_node
from speer_common.params import ParamSpec, declare
from speer_common.paths import config_dir
from speer_common.plan import (
    BotParams,
    InputError,
    LauncherParams,
    LaunchSite,
    LaunchSolution,
    PitGeometry,
)
from speer_launcher.flight_dynamics.air import VACUUM, Air, air_from_scenario
from speer_launcher.flight_dynamics.margin import ErrorBudget, predict, solve_with_margin
from speer_launcher.flight_dynamics.solver import MODELS, SolverConfig, solve

FRAME_ID = "launcher"  # DESIGN "Frames": origin at the tube exit, x toward the pit, y left, z up


def motor_for(name: str) -> Motor:
    return load_motor(name, config_dir() / "motors")


def geometry_for(scenario: str) -> PitGeometry:
    return load_scenario_geometry(scenario_path(scenario, config_dir()))[0]


def air_for(scenario: str) -> Air:
    return air_from_scenario(load_scenario_geometry(scenario_path(scenario, config_dir()))[1])


def launcher_for(path: str) -> LauncherParams:
    return load_launcher(path or config_dir() / "launcher.yaml")


def bot_for(path: str) -> BotParams:
    return load_bot(path or config_dir() / "bot.yaml")


class Loaded(NamedTuple):
    """The files and pit the current parameters name, parsed once (when they are set)."""

    motor: Motor
    launcher: LauncherParams
    bot: BotParams
    geometry: PitGeometry
    air: Air = VACUUM  # the scenario's body and atmosphere as the solver reads them (air.py)


FILE_PARAMS = ("motor", "launcher_config", "bot_config", "scenario")
LOADED_PARAMS = (*FILE_PARAMS, "lip_distance_m", "floor_depth_m", "far_wall_distance_m", "launch_angle_rad")


def load_all(values: Mapping[str, Any], current: Loaded | None = None, changed: Iterable[str] = ()) -> Loaded:
    """Parse what `values` names, reusing `current` for the parameters not in `changed`, and
    check launch_angle_rad against the launcher's limits. InputError names the parameter."""
    changed = set(changed) if current is not None else set(LOADED_PARAMS)

    def load(name: str, loader: Callable[[str], Any], old: Any) -> Any:
        if name not in changed:
            return old
        try:
            return loader(str(values[name]))
        except InputError as exc:
            raise InputError(f"{name}={values[name]!r}: {exc}") from None

    motor = load("motor", motor_for, current and current.motor)
    launcher = load("launcher_config", launcher_for, current and current.launcher)
    bot = load("bot_config", bot_for, current and current.bot)
    if values["scenario"]:  # the scenario's geometry: is the pit (lip/floor/far-wall parameters unused)
        geometry = load("scenario", geometry_for, current and current.geometry)
        air = load("scenario", air_for, current and current.air)
    else:
        air = VACUUM
        geometry = PitGeometry(
            lip_distance_m=float(values["lip_distance_m"]),
            floor_depth_m=float(values["floor_depth_m"]),
            far_wall_distance_m=float(values["far_wall_distance_m"]),
        )
    th = float(values["launch_angle_rad"])
    lo, hi = launcher.min_launch_angle_rad, launcher.max_launch_angle_rad
    if not lo - 1e-12 <= th <= hi + 1e-12:
        raise InputError(
            f"launch_angle_rad={th:g} ({math.degrees(th):.1f} deg) is outside the launcher's "
            f"{lo:.4f}-{hi:.4f} rad ({math.degrees(lo):.1f}-{math.degrees(hi):.1f} deg)"
        )
    return Loaded(motor, launcher, bot, geometry, air)


SOLVER_DEFAULTS = SolverConfig()  # the one place the solver's tuning defaults live (config.py)
# node parameters that are SolverConfig fields, passed through as they are
SOLVER_PARAMS = (
    "model",
    "min_lip_clearance_m",
    "lip_crossing_margin_m",
    "auto_min_lip_clearance_m",
    "auto_spring_margin",
    "min_turns_per_burn",
    "spin_direction",
    "max_touchdown_speed_mps",
    "stop_height_m",
)

SPECS = (
    ParamSpec("model", SOLVER_DEFAULTS.model, "solver model", choices=MODELS),
    ParamSpec("motor", "D12", "motor name in config/motors or a .eng path"),
    ParamSpec("gravity_mps2", 1.62, "gravity magnitude, m/s^2", min_value=0.01, max_value=30.0),
    ParamSpec("auto_angle", True, "landing_site previews: true: the solver picks the angle; false: launch_angle_rad"),
    ParamSpec(
        "launch_angle_rad",
        math.radians(45.0),
        "landing_site previews: the angle when auto_angle is false, rad (within the launcher's min/max)",
        min_value=0.0,
        max_value=1.57,
    ),
    ParamSpec(
        "scenario",
        "",
        "scenario YAML (path or name in config/scenarios); its geometry: is the pit, its body/atmosphere the air",
    ),
    ParamSpec(
        "launcher_config",
        "",
        "launcher YAML (LauncherParams); empty = <config dir>/launcher.yaml",
    ),
    ParamSpec("bot_config", "", "bot YAML (BotParams); empty = <config dir>/bot.yaml"),
    ParamSpec("lip_distance_m", 5.0, "near lip distance, m (no scenario)", min_value=0.1, max_value=500.0),
    ParamSpec("floor_depth_m", 40.0, "floor depth, m (no scenario)", min_value=0.1, max_value=2000.0),
    ParamSpec("far_wall_distance_m", 70.0, "far wall distance, m (no scenario)", min_value=0.2, max_value=2000.0),
    ParamSpec(
        "min_lip_clearance_m",
        SOLVER_DEFAULTS.min_lip_clearance_m,
        "required gap over the lip, m",
        min_value=-1.0,
        max_value=10.0,
    ),
    ParamSpec(
        "lip_crossing_margin_m",
        SOLVER_DEFAULTS.lip_crossing_margin_m,
        "gap over the lip for (lip, depth) targets, m",
        min_value=0.0,
        max_value=10.0,
    ),
    ParamSpec(
        "auto_min_lip_clearance_m",
        SOLVER_DEFAULTS.auto_min_lip_clearance_m,
        "auto angle keeps this gap, m",
        min_value=0.0,
        max_value=10.0,
    ),
    ParamSpec(
        "auto_spring_margin",
        SOLVER_DEFAULTS.auto_spring_margin,
        "auto angle leaves this share of spring travel and force unused",
        min_value=0.0,
        max_value=0.9,
    ),
    ParamSpec(
        "min_turns_per_burn",
        SOLVER_DEFAULTS.min_turns_per_burn,
        "spin floor, turns per burn",
        min_value=0.0,
        max_value=20.0,
    ),
    ParamSpec(
        "spin_direction",
        SOLVER_DEFAULTS.spin_direction,
        "+1 or -1 about the mean-thrust axis",
        min_value=-1,
        max_value=1,
        check=lambda v: None if v in (1, -1) else f"spin_direction must be +1 or -1, got {v}",
    ),
    ParamSpec(
        "max_touchdown_speed_mps",
        SOLVER_DEFAULTS.max_touchdown_speed_mps,
        "refuse plans predicted to land faster, m/s",
        min_value=0.01,
        max_value=10.0,
    ),
    ParamSpec(
        "stop_height_m",
        SOLVER_DEFAULTS.stop_height_m,
        "finite model: rest this high above floor contact at burn end, then free fall, m",
        min_value=0.0,
        max_value=5.0,
    ),
    ParamSpec(
        "error_budget",
        True,
        "finite model: raise the stop height to confidence x the burn-end height's 1-sigma error (margin.py)",
    ),
    ParamSpec(
        "budget_timing_sigma_s",
        0.006,
        "1-sigma ignition timing error left after the closed loop, s (light gate: 18.7 mm/s x ~0.35 s per m/s)",
        min_value=0.0,
        max_value=1.0,
    ),
    ParamSpec(
        "budget_range_sigma_m",
        0.1,
        "1-sigma range error floor, m (the SF11's accuracy; a site's own range_stddev_m counts if larger)",
        min_value=0.0,
        max_value=10.0,
    ),
    ParamSpec(
        "budget_elevation_sigma_rad",
        math.radians(0.2),
        "1-sigma elevation error floor, rad (a site's own elevation_stddev_rad counts if larger)",
        min_value=0.0,
        max_value=0.5,
    ),
    ParamSpec(
        "budget_confidence_sigma",
        1.0,
        "the margin in sigmas of the burn-end height error",
        min_value=0.0,
        max_value=10.0,
    ),
    ParamSpec(
        "budget_motor_lot",
        True,
        "the budget takes the motor lot's impulse and burn-time scatter and the igniter's delay spread "
        "(config/motor_lot.yaml)",
    ),
    ParamSpec(
        "motor_lot_file",
        "",
        "the motor lot the budget takes (a motor_lot.yaml, a path or a name in config/; bin/speer calibrate "
        "motor --lot writes one); empty: config/motor_lot.yaml",
    ),
    ParamSpec(
        "robust_stop",
        False,
        "the stop height that lands the most for the error budget (margin.robust_stop) instead of "
        "confidence x sigma",
    ),
    ParamSpec(
        "max_out_of_plane_m",
        0.05,
        "a site further than this off the launch plane (position.y, or azimuth_rad at its distance) is refused, m",
        min_value=0.0,
        max_value=1.0,
    ),
)


def solution_to_msg(
    sol: LaunchSolution, site_id: int = 0, air: Air = VACUUM, bot_radius_m: float | None = None
) -> LaunchSolutionMsg:
    """The plan's message, with the air it was made in and the bot's radius: what the sequencer's
    retime needs to re-solve the ignition in the plan's own model (mission/convert.py air_from_msg)."""
    msg = LaunchSolutionMsg()
    msg.site_id = int(site_id)
    msg.feasible = bool(sol.feasible)
    msg.reason = sol.reason or "ok"
    msg.model = sol.model
    msg.motor = sol.motor
    msg.gravity_mps2 = sol.gravity_mps2
    msg.bot_mass_kg = sol.bot_mass_kg
    msg.site.x, msg.site.z = sol.site_x_m, sol.site_z_m
    for name in (
        "launch_angle_rad",
        "launch_speed_mps",
        "spring_compression_m",
        "coast_time_s",
        "impact_speed_mps",
        "thrust_axis_rad",
        "cone_angle_rad",
        "spin_rate_radps",
        "cone_phase_rad",
        "ignition_time_s",
        "burn_time_s",
        "predicted_touchdown_speed_mps",
        "lip_clearance_m",
        "impulse_required_ns",
        "impulse_available_ns",
        "side_impulse_ratio",
    ):
        setattr(msg, name, float(getattr(sol, name)))
    msg.stop_height_m = float(sol.extras.get("stop_height_m", 0.0))
    msg.rest_height_m = float(sol.extras.get("rest_height_m", math.nan))
    msg.stepper_target_microsteps = int(sol.stepper_target_microsteps)
    msg.impact_velocity_mps.x, msg.impact_velocity_mps.z = sol.impact_velocity_mps
    msg.wheel_speeds_radps = [float(w) for w in sol.wheel_speeds_radps]
    msg.atmosphere = air.kind
    msg.air_density_kgpm3 = float(air.density_kgpm3)
    msg.air_viscosity_pas = float(air.viscosity_pas)
    msg.air_cd_scale = float(air.cd_scale)
    msg.air_cd_sigma_rel = float(air.cd_sigma_rel)
    msg.air_density_sigma_rel = float(air.density_sigma_rel)
    msg.bot_radius_m = float(BotParams().radius_m if bot_radius_m is None else bot_radius_m)
    return msg


def site_from_msg(site: LandingSite, max_out_of_plane_m: float = 0.05) -> LaunchSite:
    """The site's position if it is set, else its range and elevation. InputError if the site is
    in a frame other than the launcher's (nothing here transforms between frames) or lies off the
    launch plane: position.y, or the azimuth's sideways offset at the site's horizontal distance,
    beyond max_out_of_plane_m (the plane is the launcher's azimuth; the solver cannot turn it)."""
    frame = site.header.frame_id
    if frame not in ("", FRAME_ID):
        raise InputError(f"site frame_id {frame!r} is not {FRAME_ID!r} (the solver does not transform frames)")
    p = site.position
    for name, v in (("position.x", p.x), ("position.y", p.y), ("position.z", p.z), ("azimuth_rad", site.azimuth_rad)):
        if not math.isfinite(v):
            raise InputError(f"site {name} must be finite, got {v}")
    by_position = p.x != 0.0 or p.y != 0.0 or p.z != 0.0
    out = LaunchSite(p.x, p.z) if by_position else LaunchSite.from_range_elevation(site.range_m, site.elevation_rad)
    if abs(p.y) > max_out_of_plane_m:
        raise InputError(
            f"site position.y {p.y:.3f} m is off the launch plane (max {max_out_of_plane_m:.3f} m): the plane is "
            "the launcher's azimuth and the solver plans in it only (turn the launcher toward the site)"
        )
    horizontal = math.hypot(p.x, p.y) if by_position else out.x_m
    sideways = horizontal * math.sin(abs(site.azimuth_rad)) if abs(site.azimuth_rad) < math.pi / 2 else horizontal
    if sideways > max_out_of_plane_m:
        raise InputError(
            f"site azimuth_rad {site.azimuth_rad:.4f} ({math.degrees(site.azimuth_rad):.2f} deg) is not the "
            f"launcher's (0 in the launch frame): {sideways:.3f} m off the launch plane at {horizontal:.2f} m "
            f"(max {max_out_of_plane_m:.3f} m; turn the launcher toward the site)"
        )
    return out


class TrajectorySolverNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("trajectory_solver", **kwargs)
        self.params = declare(self, SPECS)
        self.diagnostics = DiagnosticsPublisher(self, "solver", "trajectory_solver")
        self.solves = 0
        self.refusals = 0
        self.input_errors = 0
        self.commits = 0
        self.latest: LaunchSolution | None = None  # the committed plan (what `solution` latches)
        try:  # parse the files once; a bad one, or an angle outside the launcher's limits, stops the node
            self.loaded = load_all(self.params)
        except InputError as exc:
            raise StartupError(str(exc)) from None
        self._staged: tuple[dict[str, Any], Loaded] | None = None
        self.add_on_set_parameters_callback(self._check_set)
        self.add_post_set_parameters_callback(self._adopt_set)
        latched = QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE
        )
        self.pub = self.create_publisher(LaunchSolutionMsg, "solution", latched)
        self.preview_pub = self.create_publisher(LaunchSolutionMsg, "preview", 10)
        self.srv = self.create_service(SolveLaunch, "solve", self.on_solve)
        self.sub = self.create_subscription(LandingSite, "landing_site", self.on_landing_site, 10)

    def geometry(self) -> PitGeometry:
        return self.loaded.geometry

    def _check_set(self, params: list[Any]) -> SetParametersResult:
        """Parse the files a set names (only those) and check the angle against the launcher;
        the result is adopted by _adopt_set once every check has accepted the set."""
        self._staged = None
        changed = [p.name for p in params if p.name in LOADED_PARAMS]
        if not changed:
            return SetParametersResult(successful=True)
        values = {**self.params, **{p.name: p.value for p in params}}
        try:
            loaded = load_all(values, self.loaded, changed)
        except InputError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._staged = ({k: values[k] for k in LOADED_PARAMS}, loaded)
        return SetParametersResult(successful=True)

    def _adopt_set(self, _params: list[Any]) -> None:
        staged, self._staged = self._staged, None
        if staged is not None and all(self.params[k] == v for k, v in staged[0].items()):
            self.loaded = staged[1]

    def solver_config(self, model: str = "") -> SolverConfig:
        """SolverConfig of the current parameters (model "" = the `model` parameter)."""
        values = {name: self.params[name] for name in SOLVER_PARAMS}
        return SolverConfig(**{**values, "model": model or str(values["model"])})

    def plan(
        self, site: LandingSite, angle_rad: float | None = None, model: str = "", *, auto_angle: bool | None = None
    ) -> LaunchSolution:
        """Solve one site with the current parameters; InputError on bad input. The angle: auto
        if auto_angle is true, angle_rad if given, else the `auto_angle`/`launch_angle_rad`
        parameters (the landing_site topic's what-ifs)."""
        p = self.params
        config = self.solver_config(model)
        if auto_angle is None and angle_rad is None:  # no request: the parameters choose
            auto_angle = bool(p["auto_angle"])
            angle_rad = float(p["launch_angle_rad"])
        loaded = self.loaded  # parsed when the parameters were set, not per solve
        target = site_from_msg(site, float(p["max_out_of_plane_m"]))

        angle = None if auto_angle else angle_rad
        kw: dict[str, Any] = dict(gravity_mps2=float(p["gravity_mps2"]), angle_rad=angle, bot=loaded.bot,
                                  launcher=loaded.launcher, config=config, air=loaded.air)
        if not (config.model == "finite" and bool(p["error_budget"])):
            return solve(target, loaded.geometry, loaded.motor, **kw)
        # the margin from the error budget (a stop high and a short fall is survivable, an impact is not)
        return solve_with_margin(target, loaded.geometry, loaded.motor, budget=self.error_budget(site),
                                 robust=bool(p["robust_stop"]), **kw)

    def error_budget(self, site: LandingSite) -> ErrorBudget:
        """The 1-sigma errors this plan still carries: the closed loop's timing (a parameter), the
        site's own range and elevation spread where they exceed the sensor floors, a blind site's
        map height sigma, and the motor lot's scatter (budget_motor_lot)."""
        p = self.params

        def at_least(floor: float, own: float) -> float:
            return max(floor, own) if math.isfinite(own) else floor

        map_sigma = float(site.height_stddev_m) if site.blind else 0.0
        budget = ErrorBudget(
            timing_sigma_s=float(p["budget_timing_sigma_s"]),
            range_sigma_m=at_least(float(p["budget_range_sigma_m"]), float(site.range_stddev_m)),
            elevation_sigma_rad=at_least(float(p["budget_elevation_sigma_rad"]), float(site.elevation_stddev_rad)),
            confidence_sigma=float(p["budget_confidence_sigma"]),
            site_height_sigma_m=map_sigma if math.isfinite(map_sigma) and map_sigma > 0 else 0.0,
        ).with_air(self.loaded.air)
        if not bool(p["budget_motor_lot"]):
            return budget
        name = str(p["motor_lot_file"])
        if not name:
            return budget.with_lot(default_lot())
        path = Path(name) if Path(name).is_absolute() or Path(name).exists() else config_dir() / name
        return budget.with_lot(load_motor_lot(path))

    def _answer(self, sol: LaunchSolution, site: LandingSite) -> LaunchSolutionMsg:
        """The stamped message of a plan, counted (published by the caller, if at all)."""
        msg = solution_to_msg(sol, site.site_id, self.loaded.air, self.loaded.bot.radius_m)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = FRAME_ID
        msg.blind_target = bool(site.blind)
        msg.predicted_landed_fraction = math.nan
        if sol.feasible and sol.model == "finite" and bool(self.params["error_budget"]):
            budget = self.error_budget(site)
            msg.site_height_stddev_m = budget.site_height_sigma_m
            # what this plan expects under its own error budget: for a blind target, the number that matters
            landed, _, _ = predict(sol, budget, float(sol.extras.get("stop_height_m", 0.0)))
            msg.predicted_landed_fraction = landed
            if site.blind:
                msg.reason = (f"ok (blind target from {site.map_source or 'a map'}: height 1-sigma "
                              f"{budget.site_height_sigma_m:.2f} m, {100 * landed:.0f} % expected to land <= 2 m/s)")
        self.solves += 1
        self.refusals += 0 if sol.feasible else 1
        self._report()
        return msg

    def _report(self) -> None:
        self.diagnostics.health.ok(
            f"solves {self.solves}, refusals {self.refusals}, input errors {self.input_errors}, commits {self.commits}"
        )

    async def on_solve(self, request: SolveLaunch.Request, response: SolveLaunch.Response) -> SolveLaunch.Response:
        """A what-if, or with commit the plan for launch: only a feasible committed plan is latched.
        The solve runs on a thread of its own: an air plan's angle search takes seconds, and in the
        composed launcher the other nodes' timers (the Tic's command timeout, the 50 Hz loops) must
        not wait for it."""
        response.committed = False
        try:
            if request.auto_angle and request.launch_angle_rad != 0.0:
                raise InputError(
                    f"launch_angle_rad {request.launch_angle_rad:g} given with auto_angle true "
                    "(set auto_angle false to fly that angle)"
                )
            site, angle, model, auto = (request.site, float(request.launch_angle_rad), request.model,
                                        bool(request.auto_angle))
            sol = await run_in_thread(self, lambda: self.plan(site, angle, model, auto_angle=auto), name="solve")
        except InputError as exc:
            self.input_errors += 1
            self.diagnostics.health.warn(f"input error: {exc}")
            response.success = False
            response.message = f"input error: {exc}"
            return response
        msg = self._answer(sol, request.site)
        response.solution = msg
        response.success = sol.feasible
        if request.commit and sol.feasible:
            self.latest = sol
            self.commits += 1
            self.pub.publish(msg)
            self._report()
            response.committed = True
            response.message = "ok (committed: latched on solution)"
        elif sol.feasible:
            response.message = "ok (what-if: not committed)"
        else:
            kept = "the latched solution is unchanged" if request.commit else "what-if"
            response.message = f"infeasible: {sol.reason} (not committed: {kept})"
        return response

    def on_landing_site(self, site: LandingSite) -> None:
        """A what-if for every site heard, on `preview`; never on `solution`."""
        try:
            sol = self.plan(site)
        except InputError as exc:
            self.input_errors += 1
            self.diagnostics.health.warn(f"input error: landing_site {site.site_id}: {exc}")
            self.get_logger().warning(f"landing_site {site.site_id}: {exc}", throttle_duration_sec=5.0)
            return
        self.preview_pub.publish(self._answer(sol, site))


def main() -> int:
    return run_node(TrajectorySolverNode)
