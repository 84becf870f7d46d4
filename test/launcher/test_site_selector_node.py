"""camera_node (sim) + site_selector_node + rangefinder_node (sim) + sim_world in one executor: the
selector picks a site in the rendered image, the rangefinder measures it through the world's ray
cast, landing_site is published; bad inputs are answered with reasons and the nodes keep running."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest


def _call(peer: Any, spin_until: Any, srv_type: Any, name: str, req: Any, timeout_s: float = 90.0) -> Any:
    client = peer.create_client(srv_type, name)
    spin_until(client.service_is_ready, 30.0, f"{name} service")
    fut = client.call_async(req)
    spin_until(fut.done, timeout_s, f"{name} answer")
    return fut.result()


def test_select_site_measures_and_publishes_a_lit_boulder_free_site(
    ros_context: Any, executor: Any, make_node: Any, spin_until: Any
) -> None:
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import Image
    from speer_msgs.msg import LandingSite
    from speer_msgs.srv import SelectSite

    from speer_launcher.nodes.camera_node import CameraNode
    from speer_launcher.nodes.rangefinder_node import RangefinderNode
    from speer_launcher.nodes.site_selector_node import SiteSelectorNode
    from speer_sim.nodes.sim_world_node import SimWorldNode

    world = SimWorldNode(context=ros_context)
    cam = CameraNode(context=ros_context, namespace="/launcher", parameter_overrides=[
        Parameter("width", value=160), Parameter("height", value=120), Parameter("rate_hz", value=5.0)])
    rf = RangefinderNode(context=ros_context, namespace="/launcher")
    sel = SiteSelectorNode(context=ros_context, namespace="/launcher")
    for n in (world, cam, rf, sel):
        executor.add_node(n)
    peer = make_node("site_peer")
    sites: list[Any] = []
    overlays: list[Any] = []
    peer.create_subscription(LandingSite, "/launcher/landing_site", sites.append, 10)
    peer.create_subscription(Image, "/launcher/site_overlay", overlays.append, 10)
    early = _call(peer, spin_until, SelectSite, "/launcher/site_selector/select_site", SelectSite.Request())
    if not early.success:  # the camera is still rendering: said so, not a site
        assert "no image" in early.message or "camera_info" in early.message
    spin_until(lambda: sel.image is not None and sel.intrinsics is not None, 120.0, "a rendered frame")
    res = _call(peer, spin_until, SelectSite, "/launcher/site_selector/select_site", SelectSite.Request())
    assert res.success, res.message
    assert "not checked by the solver: solve not ready" in res.message  # no solver in this graph: said so
    s = res.site
    assert s.range_measured and s.header.frame_id == "launcher" and 0 < s.score <= 1
    assert 0 <= s.pixel_u < 160 and 0 <= s.pixel_v < 120
    spin_until(lambda: bool(sites) and bool(overlays), 30.0, "landing_site and site_overlay")
    assert sites[-1].site_id == s.site_id and overlays[-1].encoding == "bgr8"
    sc = world.world.sc
    p = np.array([s.position.x, s.position.y, s.position.z])
    zf = float(sc.terrain().floor_height(np.array([p[0]]), np.array([p[1]]))[0])
    assert p[2] == pytest.approx(zf, abs=0.5)  # the measured point lies on the true floor
    b = np.asarray(sc.terrain().boulders)
    assert np.min(np.hypot(b[:, 0] - p[0], b[:, 1] - p[1]) - b[:, 2]) > 0.0
    # a second bot: the first site excluded
    req = SelectSite.Request(exclude_site_ids=[s.site_id], exclusion_radius_m=4.0)
    again = _call(peer, spin_until, SelectSite, "/launcher/site_selector/select_site", req)
    assert again.success, again.message
    assert math.hypot(again.site.position.x - p[0], again.site.position.y - p[1]) >= 3.5
    assert "excluded" in list(again.reject_reasons)
    # readings that spread (here: the SF11's own 0.1 m noise against a 1 cm limit) are no site
    sel.set_parameters([Parameter("max_range_stddev_m", value=0.01), Parameter("max_sites", value=2)])
    shaky = _call(peer, spin_until, SelectSite, "/launcher/site_selector/select_site", SelectSite.Request())
    assert not shaky.success and "unsteady range (measured) 2" in shaky.message, shaky.message
    sel.set_parameters([Parameter("max_range_stddev_m", value=0.3)])
    # the trajectory solver has the last word: a measured site it refuses is passed over, asked as
    # a what-if in the launch plane (the rover turned onto it), never committed
    asked: list[Any] = []

    def solver(req: Any, resp: Any) -> Any:
        asked.append(req)
        if len(asked) == 1:
            resp.success, resp.message = False, "infeasible: spring travel"
            resp.solution.feasible, resp.solution.reason = False, "spring travel: compression 10.48 cm > limit 10.00 cm"
        else:
            resp.success, resp.message = True, "ok (what-if: not committed)"
            resp.solution.feasible = True
        return resp

    from speer_msgs.srv import SolveLaunch

    peer.create_service(SolveLaunch, "/launcher/solve", solver)
    spin_until(sel.solve_client.service_is_ready, 10.0, "the solver's service")
    checked = _call(peer, spin_until, SelectSite, "/launcher/site_selector/select_site", SelectSite.Request())
    assert checked.success and "not checked" not in checked.message, checked.message
    assert len(asked) == 2 and "unplannable (solver)" in list(checked.reject_reasons), checked
    assert all(not r.commit and r.auto_angle and r.site.position.y == 0.0 and r.site.azimuth_rad == 0.0
               for r in asked)
    q = checked.site.position  # the answered site is the second asked, turned into the plane
    assert asked[1].site.position.x == pytest.approx(math.hypot(q.x, q.y), abs=1e-9)
    assert asked[1].site.position.z == pytest.approx(q.z, abs=1e-9)
    assert math.hypot(asked[0].site.position.x - asked[1].site.position.x,
                      asked[0].site.position.z - asked[1].site.position.z) > 0.0
    # a black frame: refused with the reason, nothing published, the node keeps running
    n_sites = len(sites)
    cam.set_parameters([Parameter("fault", value="black")])
    spin_until(lambda: sel.image is not None and float(sel.image.mean()) == 0.0, 30.0, "a black frame")
    black = _call(peer, spin_until, SelectSite, "/launcher/site_selector/select_site", SelectSite.Request())
    assert not black.success and "black image" in black.message
    assert len(sites) == n_sites


def test_selector_without_rangefinder_or_with_bad_camera_info_says_why(
    ros_context: Any, executor: Any, make_node: Any, spin_until: Any
) -> None:
    from sensor_msgs.msg import CameraInfo, Image
    from speer_msgs.srv import SelectSite

    from speer_launcher.nodes.site_selector_node import SiteSelectorNode
    from speer_launcher.sensing.camera_model import imx219
    from speer_sim.sensors.site_scenes import make_scene, small_pit_spec

    sel = SiteSelectorNode(context=ros_context, namespace="/lonely")
    executor.add_node(sel)
    peer = make_node("lonely_peer")
    img_pub = peer.create_publisher(Image, "/lonely/camera/image_raw", 2)
    info_pub = peer.create_publisher(CameraInfo, "/lonely/camera/camera_info", 2)
    from speer_launcher.nodes.camera_node import camera_info_msg, image_msg

    scene = make_scene(small_pit_spec(1), sel.head, 96, 72, 1)
    frame = (scene.image * 255).astype(np.uint8)
    bad = camera_info_msg(imx219(96, 72), peer.get_clock().now().to_msg(), "camera_optical")
    bad.k = [0.0, 0.0, 48.0, 0.0, 0.0, 36.0, 0.0, 0.0, 1.0]
    spin_until(lambda: sel.count_publishers("/lonely/camera/image_raw") > 0, 10.0, "discovery")

    def publish() -> None:
        img_pub.publish(image_msg(frame, peer.get_clock().now().to_msg(), "camera_optical"))
        info_pub.publish(bad)

    timer = peer.create_timer(0.1, publish)
    spin_until(lambda: sel.image is not None and sel.info_error != "no camera_info received", 30.0, "inputs")
    res = _call(peer, spin_until, SelectSite, "/lonely/site_selector/select_site", SelectSite.Request())
    assert not res.success and "focal length" in res.message
    peer.destroy_timer(timer)
    info_pub.publish(camera_info_msg(imx219(96, 72), peer.get_clock().now().to_msg(), "camera_optical"))
    spin_until(lambda: sel.intrinsics is not None, 30.0, "good camera_info")
    sel.prior = type(sel.prior)(1.2, 17.2, 16.0, 12.0)  # the scene's pit
    sel.params["check_reachable"] = False
    res = _call(peer, spin_until, SelectSite, "/lonely/site_selector/select_site", SelectSite.Request())
    assert not res.success and "rangefinder unavailable" in res.message
    # a rangefinder that takes the request and never answers (hung, or died mid-call) holds nothing:
    # the selection gives up after the measurement's timeout and its slack, saying so
    from rclpy.parameter import Parameter
    from rclpy.task import Future
    from speer_msgs.srv import MeasureRange

    never: Future = Future()

    async def hung(_req: Any, _resp: Any) -> Any:
        return await never

    from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

    # its own group: the parked callback must not hold the peer's client that waits for the selection
    peer.create_service(MeasureRange, "/lonely/rangefinder/measure", hung,
                        callback_group=MutuallyExclusiveCallbackGroup())
    sel.set_parameters([Parameter("measure_timeout_s", value=0.5)])
    spin_until(sel.measure_client.service_is_ready, 10.0, "the hung rangefinder's service")
    t0 = time.monotonic()
    res = _call(peer, spin_until, SelectSite, "/lonely/site_selector/select_site", SelectSite.Request(), 30.0)
    assert not res.success and "rangefinder gave no answer in 5.5 s" in res.message, res.message
    assert time.monotonic() - t0 < 20.0
