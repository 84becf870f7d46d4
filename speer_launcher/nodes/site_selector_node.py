"""`site_selector_node` (namespace /launcher): picks the landing site the camera shows and the
rangefinder can measure.

ROS interface (relative names; under /launcher):
- subscribes `camera/image_raw` (sensor_msgs/Image: mono8, bgr8, rgb8 or mono16) and
  `camera/camera_info` (sensor_msgs/CameraInfo; k gives the intrinsics), keeps the latest of each.
- service `~/select_site` (speer_msgs/SelectSite; /launcher/site_selector/select_site): ranks the
  candidates of the latest image (speer_launcher/sensing/site_selection.py: free of boulders and
  steep slopes over the bot's footprint plus margin, lit, away from the walls, in the rangefinder's
  line of sight, inside the solver's envelope), skipping exclude_site_ids (sites this node chose
  before), exclude_positions and, with use_hint, anything farther than hint_radius_m from the hint.
  With measure_range (default), each ranked site in turn is measured through
  `rangefinder/measure` (speer_msgs/MeasureRange, the beam pointed at the site, expected range
  from the pit prior): a beam stopping short is "out of sight (measured)" and the next site is
  tried, as is one whose readings spread more than max_range_stddev_m ("unsteady range (measured)");
  the answered site has range_measured = true and its position from the measured range.
  With solver_check (default), a measured site is then planned as a what-if by the trajectory
  solver (`solve`, speer_msgs/SolveLaunch, commit false, the site turned into the launch plane):
  the envelope screen above solves in vacuum without the error budget's stop margin, the solver
  with its own air, motor lot and margin; one it refuses is "unplannable (solver)" and the next is
  tried. A solver that is not up or does not answer in solver_timeout_s leaves the site unchecked
  and the message says so.
  Response: success, message (the reasons with their candidate counts when nothing qualifies),
  site, reject_reasons/reject_counts.
- out of sight (`site_source` auto, the default: the image's candidates fail as out of sight or
  range; or `site_source` map): the site comes from the height map `prior_map` (an orbital DTM,
  or the floor map the scouts built; speer_launcher/sensing/map_sites.py): level over a fitted
  window, little relief, its height sigma within bounds, clear of the walls and of used sites,
  reachable. One in the beam's reach is ranged; the others are answered blind (`blind` true,
  `height_stddev_m` the map's, `map_source`), which the solver's error budget takes. A missing or
  malformed map file does not stop the node: the camera path works, a blind request says why.
- service `~/update_map` (speer_msgs/UpdateMap): one scout flight's downlinked frames and sidecars
  (speer_launcher/mapping/scout.py: posed on the coast from the measured exit speed and the bot's
  attitude, triangulated pairwise, gated to the floor) merged into the map; written to `map_out`.
- publishes `landing_site` (speer_msgs/LandingSite, frame "launcher", latched) on success only, and
  `site_overlay` (sensor_msgs/Image bgr8: candidates coloured by reason, green accepted, the choice
  circled) after every selection.
- `/diagnostics`: selections, failures by reason, last_error.
Parameters: sensor_head_config, scenario (the pit prior and the solver's motor/gravity; empty: the
lip_distance_m/far_wall_distance_m/pit_width_m/floor_depth_m parameters), check_reachable,
measure_range, rangefinder_service, solver_check, solver_service, solver_timeout_s, measure_samples,
measure_timeout_s, max_range_stddev_m, footprint_radius_m,
margin_m, wall_margin_m, exclusion_radius_m, hint_radius_m, shadow_level, edge_level,
slope_tolerance, rough_level, grid_step_px, max_sites.
Bad input (no image yet, black or saturated image, zero focal length, a site out of sight, no
acceptable site) is answered success=false with the reason; nothing is published as valid.
"""

from __future__ import annotations

import copy
import math
from collections import Counter
from typing import Any

import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from speer_common.composed_executor import run_in_thread
from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.errors import StartupError
from speer_common.node_main import run_node
from speer_common.params import ParamSpec, declare
from speer_common.plan import InputError, PitGeometry
from speer_common.sensor_head import SensorHead, load_sensor_head
from speer_common.service_call import call_with_timeout
from speer_launcher.mapping.height_map import HeightMap
from speer_launcher.mission.rules import in_plane_after_turn
from speer_launcher.nodes.camera_node import image_msg
from speer_launcher.sensing.camera_model import Intrinsics
from speer_launcher.sensing.image_codec import image_from_msg
from speer_launcher.sensing.map_sites import MapSite, MapSiteConfig, select_from_map
from speer_launcher.sensing.map_sites import coverage as map_sites_coverage
from speer_launcher.sensing.site_context import prior_from_scenario, solver_reachability
from speer_launcher.sensing.site_selection import Candidate, PitPrior, SelectionConfig, overlay, select
from speer_launcher.sensing.visibility import line_of_sight

FRAME_ID = "launcher"

SPECS = (
    ParamSpec("sensor_head_config", "", "sensor head YAML; empty = <config dir>/sensor_head.yaml", read_only=True),
    ParamSpec("scenario", "test_pit_40m", "scenario YAML (name or path): pit prior, motor, gravity; empty: params",
              read_only=True),
    ParamSpec("lip_distance_m", 1.2, "pit prior without a scenario: lip, m", min_value=0.1, max_value=500.0,
              read_only=True),
    ParamSpec("far_wall_distance_m", 41.2, "pit prior: far wall, m", min_value=0.2, max_value=2000.0, read_only=True),
    ParamSpec("pit_width_m", 40.0, "pit prior: width across, m", min_value=0.5, max_value=2000.0, read_only=True),
    ParamSpec("floor_depth_m", 40.0, "pit prior: floor below the tube exit, m", min_value=0.1, max_value=2000.0,
              read_only=True),
    ParamSpec("check_reachable", True, "ask the solver whether each ranked site can be planned"),
    ParamSpec("measure_range", True, "measure each ranked site with the rangefinder before answering"),
    ParamSpec("solver_check", True, "ask the trajectory solver for a what-if plan of each measured camera site (its "
              "own error budget, air and motor lot: the plan the mission will ask for) and pass over one it refuses"),
    ParamSpec("solver_service", "solve", "speer_msgs/SolveLaunch service of the trajectory solver", read_only=True),
    ParamSpec("solver_timeout_s", 30.0, "a what-if plan's timeout (an air plan's angle search takes seconds), s",
              min_value=0.1, max_value=300.0),
    ParamSpec("rangefinder_service", "rangefinder/measure", "speer_msgs/MeasureRange service", read_only=True),
    ParamSpec("measure_samples", 10, "readings per site measurement", min_value=1, max_value=1000),
    ParamSpec("measure_timeout_s", 5.0, "measurement timeout, s", min_value=0.1, max_value=120.0),
    ParamSpec("max_range_stddev_m", 0.3, "a site whose readings spread more than this is not a steady target, m",
              min_value=0.01, max_value=10.0),
    ParamSpec("footprint_radius_m", 0.04, "bot radius, m", min_value=0.0, max_value=2.0),
    ParamSpec("margin_m", 0.5, "clear ground around the bot, m", min_value=0.0, max_value=10.0),
    ParamSpec("wall_margin_m", 2.0, "keep this far from the walls, m", min_value=0.0, max_value=50.0),
    ParamSpec("exclusion_radius_m", 3.0, "default distance from excluded sites, m", min_value=0.0, max_value=100.0),
    ParamSpec("hint_radius_m", 5.0, "with use_hint: search within this of the hint, m", min_value=0.1,
              max_value=500.0),
    ParamSpec("shadow_level", 0.35, "shadow below this share of the lit-floor level", min_value=0.0, max_value=1.0),
    ParamSpec("edge_level", 0.30, "boulder edge: gradient per px above this share of the lit level", min_value=0.01,
              max_value=5.0),
    ParamSpec("slope_tolerance", 0.25, "mean level off the lit floor by more than this share: steep",
              min_value=0.01, max_value=1.0),
    ParamSpec("rough_level", 0.18, "relative intensity spread above this: rough", min_value=0.01, max_value=5.0),
    ParamSpec("grid_step_px", 0, "candidate spacing, px (0: about the footprint at the typical range)", min_value=0,
              max_value=200),
    ParamSpec("max_sites", 5, "ranked sites kept per selection", min_value=1, max_value=50),
    ParamSpec("prior_map", "", "height map of the floor (.npz, mapping/height_map.py) for sites out of sight; "
              "empty: none", read_only=True),
    ParamSpec("site_source", "auto", "camera: the image only; map: the height map only; auto: the image, and the "
              "map when the floor is out of the head's sight", read_only=True),
    ParamSpec("map_max_slope_deg", 15.0, "a map site's fitted slope limit, deg", min_value=0.0, max_value=60.0),
    ParamSpec("map_fit_radius_m", 5.0, "window a map site's slope and relief are fitted over, m", min_value=0.5,
              max_value=50.0),
    ParamSpec("map_max_relief_m", 0.5, "a map site's relief beyond the map's noise, m", min_value=0.0,
              max_value=20.0),
    ParamSpec("map_max_height_sigma_m", 3.0, "a map site's height 1-sigma limit, m", min_value=0.01,
              max_value=100.0),
    ParamSpec("map_min_coverage", 0.2, "a map must know this share of the site zone", min_value=0.0, max_value=1.0),
    ParamSpec("map_out", "", "where ~/update_map writes the merged map (.npz); empty: kept in memory only",
              read_only=True),
    ParamSpec("sun_azimuth_deg", 0.0, "the sun's azimuth (launch frame at start, from +x toward +y), deg, from the "
              "ephemeris", min_value=-360.0, max_value=360.0, read_only=True),
    ParamSpec("sun_elevation_deg", -90.0, "the sun's elevation, deg; <= 0 (the default): not given, blind sites are "
              "not screened for the rim's shadow", min_value=-90.0, max_value=90.0, read_only=True),
    ParamSpec("gravity_mps2", 1.62, "gravity without a scenario (the solver's envelope, the scout's coast), m/s^2",
              min_value=0.01,
              max_value=30.0, read_only=True),
)

SITE_SOURCES = ("auto", "camera", "map")

_REASON_TEXT = "out of sight (measured)"
_UNSTEADY_TEXT = "unsteady range (measured)"
_UNPLANNABLE_TEXT = "unplannable (solver)"
MEASURE_ANSWER_SLACK_S = 5.0  # beyond the measurement's own timeout: the head's pointing and the reply


def sun_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray | None:
    """Unit vector toward the sun (None when not given: an elevation <= 0)."""
    if not (math.isfinite(azimuth_deg) and math.isfinite(elevation_deg)) or elevation_deg <= 0.0:
        return None
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def to_launch(p_map: Any, heading_rad: float) -> np.ndarray:
    """A point of the map frame in the launch frame of a launcher turned heading_rad (about +z at the tube exit)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    x, y, z = (float(v) for v in p_map)
    return np.array([c * x + s * y, -s * x + c * y, z])


def to_map(p_launch: Any, heading_rad: float) -> np.ndarray:
    """The inverse of to_launch."""
    return to_launch(p_launch, -heading_rad)


def head_turned(head: SensorHead, heading_rad: float) -> SensorHead:
    """The sensor head of a launcher turned heading_rad about the tube exit, in the map frame: its
    mast moved round with the rover, its pan (survey and limits) offset by the turn."""
    if heading_rad == 0.0:
        return head
    from dataclasses import replace

    lo, hi = head.pan_limits_rad
    x, y, z = (float(v) for v in to_map(head.position_m, heading_rad))
    return replace(head, position_m=(x, y, z), survey_pan_rad=head.survey_pan_rad + heading_rad,
                   pan_limits_rad=(lo + heading_rad, hi + heading_rad))


class SiteSelectorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("site_selector", **kwargs)
        from sensor_msgs.msg import CameraInfo, Image
        from speer_msgs.msg import LandingSite
        from speer_msgs.srv import MeasureRange, SelectSite, SolveLaunch

        self._LandingSite, self._MeasureRange, self._SolveLaunch = LandingSite, MeasureRange, SolveLaunch
        self.params = p = declare(self, SPECS)
        try:
            self.head: SensorHead = load_sensor_head(str(p["sensor_head_config"]) or None)
            if p["scenario"]:
                self.prior, geometry, gravity, motor = prior_from_scenario(str(p["scenario"]))
            else:
                self.prior = PitPrior(float(p["lip_distance_m"]), float(p["far_wall_distance_m"]),
                                      float(p["pit_width_m"]), float(p["floor_depth_m"]))
                geometry = PitGeometry(self.prior.lip_distance_m, self.prior.floor_depth_m,
                                       self.prior.far_wall_distance_m)
                gravity, motor = float(p["gravity_mps2"]), "D12"
            self.reachable = solver_reachability(geometry, motor, gravity)
            if p["site_source"] not in SITE_SOURCES:
                raise InputError(f"site_source {p['site_source']!r} is not one of {', '.join(SITE_SOURCES)}")
        except InputError as exc:
            raise StartupError(str(exc)) from None
        self.diagnostics = DiagnosticsPublisher(self, "site_selector", "site_selector")
        # a bad map file does not stop the node: the camera still works, and a blind selection says why
        self.height_map: HeightMap | None = None
        self.map_error = "no prior_map given" if not p["prior_map"] else ""
        if p["prior_map"]:
            try:
                self.height_map = HeightMap.from_npz(str(p["prior_map"]))
            except InputError as exc:
                self.map_error = f"prior_map {p['prior_map']}: {exc}"
                self.diagnostics.health.error(type(exc).__name__, self.map_error)
                self.get_logger().error(self.map_error)
        self.image: np.ndarray | None = None
        self.image_stamp: Any = None
        self.intrinsics: Intrinsics | None = None
        self.info_error = "no camera_info received"
        self.sites: dict[int, np.ndarray] = {}  # map frame
        self.heading_rad = 0.0  # the latest request's: the launcher's turn since start
        self.next_site_id = 1
        self.failures: Counter[str] = Counter()
        self.create_subscription(Image, "camera/image_raw", self.on_image, 2)
        self.create_subscription(CameraInfo, "camera/camera_info", self.on_camera_info, 2)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.site_pub = self.create_publisher(LandingSite, "landing_site", latched)
        self.overlay_pub = self.create_publisher(Image, "site_overlay", 2)
        # the service awaits the rangefinder: it sits in its own group so that the client's answers
        # and the image subscriptions (default group) keep being served meanwhile
        self.measure_client = self.create_client(MeasureRange, str(p["rangefinder_service"]))
        self.solve_client = self.create_client(SolveLaunch, str(p["solver_service"]))
        self.create_service(SelectSite, "~/select_site", self.on_select_site,
                            callback_group=MutuallyExclusiveCallbackGroup())
        from speer_msgs.srv import UpdateMap

        self.gravity_mps2 = gravity
        self.sun_dir = sun_direction(float(p["sun_azimuth_deg"]), float(p["sun_elevation_deg"]))
        self.create_service(UpdateMap, "~/update_map", self.on_update_map,
                            callback_group=MutuallyExclusiveCallbackGroup())

    def on_image(self, msg: Any) -> None:
        try:
            self.image = image_from_msg(msg)
            self.image_stamp = msg.header.stamp
        except InputError as exc:
            self.image = None
            self.diagnostics.health.error(type(exc).__name__, str(exc))

    def on_camera_info(self, msg: Any) -> None:
        k = list(msg.k)
        try:
            self.intrinsics = Intrinsics(int(msg.width), int(msg.height), k[0], k[4], k[2], k[5])
            self.info_error = ""
        except InputError as exc:
            self.intrinsics, self.info_error = None, str(exc)
            self.diagnostics.health.error(type(exc).__name__, str(exc))

    def config(self) -> SelectionConfig:
        p = self.params
        return SelectionConfig(
            footprint_radius_m=float(p["footprint_radius_m"]), margin_m=float(p["margin_m"]),
            grid_step_px=int(p["grid_step_px"]), shadow_level=float(p["shadow_level"]),
            edge_level=float(p["edge_level"]), slope_tolerance=float(p["slope_tolerance"]),
            rough_level=float(p["rough_level"]), wall_margin_m=float(p["wall_margin_m"]),
            exclusion_radius_m=float(p["exclusion_radius_m"]), max_sites=int(p["max_sites"]),
            hint_radius_m=float(p["hint_radius_m"]),
        )

    def _fail(self, response: Any, reason: str, counts: Counter[str] | None = None) -> Any:
        response.success, response.message = False, reason
        if counts:
            response.reject_reasons = [k for k, _ in counts.most_common()]
            response.reject_counts = [int(v) for _, v in counts.most_common()]
        self.failures[reason.split(":")[0]] += 1
        self.diagnostics.health.warn(f"select_site: {reason}")
        self.diagnostics.health.count("failed_selections")
        return response

    def on_update_map(self, request: Any, response: Any) -> Any:
        """One scout flight's frames into the map (mapping/scout.py): the map is the prior with what
        every flight so far measured; nothing is replaced on a refusal."""
        from pathlib import Path

        from speer_launcher.mapping import scout

        response.success, response.map_file = False, ""
        if self.height_map is None:
            response.message = f"no map to add to: {self.map_error}"
            return response
        try:
            flight = scout.Flight(
                launch_angle_rad=float(request.launch_angle_rad), exit_speed_mps=float(request.exit_speed_mps),
                exit_speed_sigma_mps=float(request.exit_speed_sigma_mps), heading_rad=float(request.heading_rad),
                ignition_time_s=float(request.ignition_time_s), gravity_mps2=self.gravity_mps2,
                bot_id=int(request.bot_id), plan_id=int(request.plan_id))
            frames_dir = Path(str(request.frames_dir))
            if not frames_dir.is_dir():
                raise scout.ScoutError(f"frames_dir {frames_dir} is not a directory")
            res = scout.build(frames_dir, flight, self.height_map, self.prior)
        except InputError as exc:
            response.message = f"refused: {exc}"
            self.diagnostics.health.warn(f"update_map: {exc}")
            return response
        response.frames, response.pairs_used, response.cells = res.frames, res.pairs_used, res.cells
        for bad in res.rejected_files[:5]:
            self.get_logger().warning(f"update_map: {bad}")
        if res.rejected_files:
            self.diagnostics.health.count("sidecars_refused", len(res.rejected_files))
        if res.merged is None:
            response.message = f"nothing added: {res.summary()}"
            return response
        self.height_map = res.merged
        response.coverage = map_sites_coverage(self.height_map, self.prior, float(self.params["wall_margin_m"]))
        if self.params["map_out"]:
            try:
                self.height_map.to_npz(str(self.params["map_out"]))
                response.map_file = str(self.params["map_out"])
            except OSError as exc:
                self.get_logger().warning(f"update_map: cannot write {self.params['map_out']}: {exc}")
        response.success = True
        response.message = f"ok: {res.summary()}"
        self.diagnostics.health.count("map_updates")
        self.get_logger().info(f"update_map: {res.summary()}")
        return response

    def map_config(self, exclusion_radius_m: float) -> MapSiteConfig:
        p = self.params
        return MapSiteConfig(
            wall_margin_m=float(p["wall_margin_m"]), fit_radius_m=float(p["map_fit_radius_m"]),
            max_slope_rad=math.radians(float(p["map_max_slope_deg"])), max_relief_m=float(p["map_max_relief_m"]),
            max_height_sigma_m=float(p["map_max_height_sigma_m"]), exclusion_radius_m=exclusion_radius_m,
            hint_radius_m=float(p["hint_radius_m"]), min_coverage=float(p["map_min_coverage"]),
            max_sites=int(p["max_sites"]),
        )

    async def on_select_site(self, request: Any, response: Any) -> Any:
        cfg = self.config()
        if request.exclusion_radius_m > 0 and math.isfinite(request.exclusion_radius_m):
            from dataclasses import replace

            cfg = replace(cfg, exclusion_radius_m=float(request.exclusion_radius_m))
        # the map, the prior and the sites chosen so far are kept in the map frame (the heading the
        # launcher had at start); the request's positions, the image and the answer are in the launch
        # frame of the heading now
        heading = float(request.heading_rad) if math.isfinite(request.heading_rad) else 0.0
        self.heading_rad = heading
        kept = [self.sites[i] for i in request.exclude_site_ids if i in self.sites]
        given = [np.array([q.x, q.y, q.z]) for q in request.exclude_positions]
        exclude_map = kept + [to_map(p, heading) for p in given]
        unknown = [i for i in request.exclude_site_ids if i not in self.sites]
        hint = [request.hint.x, request.hint.y, request.hint.z] if request.use_hint else None
        hint_map = list(to_map(np.array(hint), heading)) if hint is not None else None
        source = str(self.params["site_source"])
        if source == "map":
            return await self._select_blind(response, cfg.exclusion_radius_m, exclude_map, hint_map, unknown, "")
        if self.image is None:
            return self._fail(response, "no image received yet")
        if self.intrinsics is None:
            return self._fail(response, f"no usable camera_info: {self.info_error}")
        try:
            # the image is taken at the heading now; the prior is in the map frame: the head is put
            # where the turn took it in the map frame, the candidates come back into the frame now
            # on a thread of its own: the ranking takes ~0.3 s here (seconds on a Pi), and the other
            # nodes' timers must not wait for it when they share one executor thread
            image, k, head, prior = self.image, self.intrinsics, head_turned(self.head, heading), self.prior
            reach = self.reachable if self.params["check_reachable"] else None
            sel = await run_in_thread(
                self, lambda: select(image, k, head, prior, cfg, exclude_map, reach, hint_m=hint_map),
                name="site_ranking")
        except InputError as exc:
            return self._fail(response, f"bad input: {exc}")
        for c in sel.sites:
            c.point_m, c.azimuth_rad = to_launch(c.point_m, heading), c.azimuth_rad - heading
        counts = Counter(sel.reject_counts)
        chosen: Candidate | None = None
        measured: Any = None
        unchecked = ""  # why the solver could not be asked about the chosen site
        if sel.ok and self.params["measure_range"]:
            for c in sel.sites:
                res, why = await self._measure(c)
                if res is None:
                    sel.reason = why
                    break
                steady = res.stddev_m <= float(self.params["max_range_stddev_m"])
                if res.success and steady:
                    planned, why = await self._solver_plans(self._site_msg(c, res, numbered=False))
                    if planned is not False:
                        chosen, measured = c, res
                        unchecked = why
                        break
                text = (_REASON_TEXT if not res.success else _UNSTEADY_TEXT if not steady else _UNPLANNABLE_TEXT)
                counts[text] += 1
                sel.grid_reason = [text if (u, v) == (c.u, c.v) else r
                                   for (u, v), r in zip(sel.grid_uv, sel.grid_reason, strict=True)]
                self.get_logger().info(f"site at pixel ({c.u:.0f}, {c.v:.0f}): " + (
                    res.message if not res.success else f"range stddev {res.stddev_m:.3f} m" if not steady
                    else f"the solver refuses it: {why}"))
            else:
                sel.reason = "no acceptable site: every ranked site failed its measurement (" + ", ".join(
                    f"{k} {v}" for k, v in counts.most_common()) + ")"
        elif sel.ok:
            chosen = sel.sites[0]
        sel.sites = [chosen] if chosen is not None else []
        sel.ok = chosen is not None
        self.overlay_pub.publish(image_msg(overlay(self.image, sel), self.get_clock().now().to_msg(), "camera_optical"))
        if chosen is None:
            why = sel.reason if sel.reason != "ok" else "no acceptable site"
            if source == "auto" and (counts["out of sight"] or counts["out of range"]):
                # the floor is beyond the head's sight: the map is the way in
                return await self._select_blind(response, cfg.exclusion_radius_m, exclude_map, hint_map, unknown,
                                                f"camera: {why}")
            return self._fail(response, why, counts)
        site = self._site_msg(chosen, measured)
        self.sites[site.site_id] = to_map(np.array([site.position.x, site.position.y, site.position.z]), heading)
        self.site_pub.publish(site)
        response.success, response.site = True, site
        response.message = "ok" + (f" (unknown exclude_site_ids ignored: {unknown})" if unknown else "") + (
            f" (not checked by the solver: {unchecked})" if unchecked else "")
        response.reject_reasons = [k for k, _ in counts.most_common()]
        response.reject_counts = [int(v) for _, v in counts.most_common()]
        self.diagnostics.health.count("selections")
        self.diagnostics.health.ok(f"site {site.site_id} score {site.score:.2f}")
        return response

    async def _select_blind(self, response: Any, exclusion_radius_m: float, exclude: list[Any],
                            hint: list[float] | None, unknown: list[int], camera_why: str) -> Any:
        """A site from the height map. One the beam can reach (line of sight over the lip by the
        prior) is ranged and answered as measured; the others are blind, with the map's height sigma."""
        lead = f"{camera_why}; " if camera_why else ""
        if self.height_map is None:
            return self._fail(response, f"{lead}no site from a map: {self.map_error}")
        sel = select_from_map(self.height_map, self.prior, self.map_config(exclusion_radius_m), exclude,
                              self.reachable if self.params["check_reachable"] else None, hint_m=hint,
                              sun_dir=self.sun_dir)
        counts = Counter(sel.reject_counts)
        if not sel.ok:
            return self._fail(response, f"{lead}{sel.reason}", counts)
        best, measured = sel.sites[0], None
        # the map's point in the launch frame of the heading now (the beam and the plan's frame)
        chosen = MapSite(to_launch(best.point_m, self.heading_rad), best.height_sigma_m, best.slope_rad,
                         best.relief_m, best.score)
        rf = self.head.rangefinder_origin(0.0, 0.0)
        if self.params["measure_range"] and bool(line_of_sight(rf, best.point_m[None, :], self.prior,
                                                               SelectionConfig().los_clearance_m,
                                                               self.head.pointing_sigma_rad)[0]):
            res, why = await self._measure(self._candidate_of(chosen))
            if res is not None and res.success and res.stddev_m <= float(self.params["max_range_stddev_m"]):
                measured = res
            else:
                self.get_logger().info(f"map site in the beam's reach but not ranged ({why or res.message}): "
                                       "answered blind")
        site = self._site_msg(self._candidate_of(chosen), measured)
        if measured is None:
            site.blind = True
            site.height_stddev_m = chosen.height_sigma_m
            site.map_source = self.height_map.source
            site.range_stddev_m = math.nan
        self.sites[site.site_id] = to_map(np.array([site.position.x, site.position.y, site.position.z]),
                                          self.heading_rad)
        self.site_pub.publish(site)
        response.success, response.site = True, site
        kind = "ranged" if measured is not None else (
            f"blind, height 1-sigma {chosen.height_sigma_m:.2f} m, the map covering {100 * sel.coverage:.0f} % "
            "of the site zone")
        response.message = f"ok ({lead}chosen from the map {self.height_map.source}: {kind})" + (
            f" (unknown exclude_site_ids ignored: {unknown})" if unknown else "")
        response.reject_reasons = [k for k, _ in counts.most_common()]
        response.reject_counts = [int(v) for _, v in counts.most_common()]
        self.diagnostics.health.count("blind_selections" if measured is None else "selections")
        self.diagnostics.health.ok(f"site {site.site_id} from the map ({'ranged' if measured else 'blind'})")
        return response

    def _candidate_of(self, m: MapSite) -> Candidate:
        """A map site in the camera path's terms: its bearing and range from the rangefinder."""
        rel = m.point_m - self.head.rangefinder_origin(0.0, 0.0)
        rng = float(np.linalg.norm(rel))
        return Candidate(math.nan, math.nan, m.point_m.copy(), rng, math.atan2(rel[1], rel[0]),
                         math.atan2(rel[2], math.hypot(rel[0], rel[1])), m.score, m.slope_rad, m.relief_m)

    async def _measure(self, c: Candidate) -> tuple[Any, str]:
        """(MeasureRange response, "") or (None, why the rangefinder could not answer)."""
        if not self.measure_client.service_is_ready():
            return None, f"rangefinder unavailable ({self.params['rangefinder_service']} not ready)"
        req = self._MeasureRange.Request(
            samples=int(self.params["measure_samples"]), timeout_s=float(self.params["measure_timeout_s"]),
            point=True, azimuth_rad=c.azimuth_rad, elevation_rad=c.elevation_rad, expected_range_m=c.range_m)
        # the rangefinder answers within the request's timeout_s; a dead one must not hold the selection
        wait_s = float(self.params["measure_timeout_s"]) + MEASURE_ANSWER_SLACK_S
        res = await call_with_timeout(self, self.measure_client, req, wait_s)
        if res is None:
            return None, f"rangefinder gave no answer in {wait_s:g} s"
        if not res.success and "blocked" not in res.message:
            return None, f"rangefinder: {res.message}"
        return res, ""

    async def _solver_plans(self, site: Any) -> tuple[bool | None, str]:
        """Would the trajectory solver plan this site once the rover has turned onto it? (True, ""),
        (False, the solver's reason) or (None, why it could not be asked). The solver is asked, not
        re-implemented: its error budget (the motor lot, the range's spread), air and stop margin are
        its parameters, so a site that passes here is not refused at the mission's solve."""
        if not self.params["solver_check"]:
            return None, ""
        if not self.solve_client.service_is_ready():
            return None, f"{self.params['solver_service']} not ready"
        site = copy.deepcopy(site)  # its position may be the measurement's own Point: never turn that
        x, _, z = in_plane_after_turn(site.position.x, site.position.y, site.position.z)
        site.position.x, site.position.y, site.position.z = x, 0.0, z
        site.azimuth_rad = 0.0
        req = self._SolveLaunch.Request(site=site, auto_angle=True, commit=False)
        res = await call_with_timeout(self, self.solve_client, req, float(self.params["solver_timeout_s"]))
        if res is None:
            return None, f"no answer from {self.params['solver_service']} in {self.params['solver_timeout_s']:g} s"
        if res.success:
            return True, ""
        if res.solution.reason:  # infeasible: the solver's numbers
            return False, str(res.solution.reason)
        return None, f"the solver could not take the site ({res.message})"

    def _site_msg(self, c: Candidate, measured: Any, numbered: bool = True) -> Any:
        s = self._LandingSite()
        s.header.stamp = self.get_clock().now().to_msg()
        s.header.frame_id = FRAME_ID
        if numbered:  # a what-if copy takes no id
            s.site_id = self.next_site_id
            self.next_site_id += 1
        s.pixel_u, s.pixel_v, s.score = c.u, c.v, c.score
        s.slope_rad = c.slope_rad
        s.roughness_m = math.nan  # a monocular image gives no height spread in metres (see site_selection)
        sigma = self.head.pointing_sigma_rad
        if measured is not None:
            s.range_measured = True
            s.range_m, s.range_stddev_m = float(measured.mean_m), float(measured.stddev_m)
            s.azimuth_rad, s.elevation_rad = float(measured.azimuth_rad), float(measured.elevation_rad)
            s.position = measured.point
        else:
            s.range_measured = False
            s.range_m, s.range_stddev_m = c.range_m, math.nan
            s.azimuth_rad, s.elevation_rad = c.azimuth_rad, c.elevation_rad
            s.position.x, s.position.y, s.position.z = (float(v) for v in c.point_m)
        s.elevation_stddev_rad = sigma
        s.blind, s.height_stddev_m, s.map_source = False, math.nan, ""
        return s


def main() -> int:
    return run_node(SiteSelectorNode)
