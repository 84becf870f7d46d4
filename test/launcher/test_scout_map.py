"""The scout's floor map from its downlinked frames: sidecars and a flight as the launcher knows
them, frames rendered of a known terrain along that flight, the map within its stated error where
the frames reached and the prior kept elsewhere; hostile sidecars refused by name."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from speer_launcher.mapping import scout
from speer_launcher.sensing.pit_prior import PitPrior

FLIGHT = scout.Flight(launch_angle_rad=math.radians(24.0), exit_speed_mps=4.02, exit_speed_sigma_mps=0.015,
                      heading_rad=0.0, ignition_time_s=7.25, gravity_mps2=1.62, bot_id=1, plan_id=1)
BORE, OX = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])


def _quat_of(r: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return [float(w), float(x), float(y), float(z)]


def _sidecar(n: int, t: float | None, q: list[float] | None, sigma: float | None = 0.002, **over: Any) -> dict:
    d = {"format": 1, "image": f"cam0_{n:06d}.jpg", "bot_id": 1, "plan_id": 1, "imu_time_s": 40.0 + (t or 0.0),
         "t_since_separation_s": t, "state": "COAST", "attitude_wxyz": q, "attitude_sigma_rad": sigma if q else None,
         "camera": {"boresight_body": BORE.tolist(), "optical_x_body": OX.tolist(), "width": 320, "height": 240}}
    d.update(over)
    return d


@pytest.fixture(scope="module")
def descent(tmp_path_factory: Any) -> tuple[Path, Any, PitPrior]:
    return render_descent(tmp_path_factory.mktemp("downlink"))


def render_descent(d: Path) -> tuple[Path, Any, PitPrior]:
    """Four frames of the last 1.5 s of the coast of a flight into pit_40m_standoff (21 to 12 m above
    the floor), 0.5 s apart, the camera sweeping its cone (the render has no roll: the attitude is
    the one that gives that view)."""
    import cv2

    from speer_launcher.mapping.stereo import CameraPose
    from speer_sim.sensors.camera_render import CameraIntrinsics, render
    from speer_sim.world import scenario

    sc = scenario.load("pit_40m_standoff")
    r_body_cam = np.stack([OX, np.cross(BORE, OX), BORE], axis=1)
    rng = np.random.default_rng(4)
    for n, t in enumerate((5.5, 6.0, 6.5, 7.0)):
        p, _ = FLIGHT.position_m(t)
        yaw, pitch = 0.6 + 0.2 * n, math.radians(-70.0 + 2.0 * n)  # the camera sweeping its cone
        pose = CameraPose.from_yaw_pitch(p, yaw, pitch, 0.0, 0.0)
        img = render(sc.terrain(), p, yaw, pitch, sc.sun_direction(), CameraIntrinsics.imx219(320, 240))
        img8 = np.clip(np.round(img * 255.0 + rng.normal(0.0, 1.0, img.shape)), 0, 255).astype(np.uint8)
        cv2.imwrite(str(d / f"cam0_{n:06d}.jpg"), img8, [cv2.IMWRITE_JPEG_QUALITY, 92])
        r_world_body = pose.r_world_cam @ r_body_cam.T
        sidecar = _sidecar(n, t, _quat_of(r_world_body), sigma=0.003 + 0.0005 * n)  # the gyro's sigma grows
        (d / f"cam0_{n:06d}.json").write_text(json.dumps(sidecar))
    # frames the map must not use: before separation, in the burn, without an attitude
    (d / "cam0_000010.json").write_text(json.dumps(_sidecar(10, None, None)))
    (d / "cam0_000011.json").write_text(json.dumps(_sidecar(11, 7.8, [1.0, 0.0, 0.0, 0.0])))
    (d / "cam0_000012.json").write_text(json.dumps(_sidecar(12, 5.5, None)))
    g = sc.geometry
    prior = PitPrior(g.lip_distance_m, g.far_wall_distance_m, sc.terrain_spec.width_m, g.floor_depth_m)
    return d, sc, prior


def test_the_scouts_descent_maps_the_floor_within_its_stated_error_and_keeps_the_prior_elsewhere(
    descent: tuple[Path, Any, PitPrior]
) -> None:
    d, sc, prior = descent
    base = sc.prior_height_map()
    res = scout.build(d, FLIGHT, base, prior)
    assert res.frames == 7 and res.posed == 4, res.summary()
    assert res.pairs_used >= 2 and res.points > 500 and res.cells > 100, res.summary()
    assert res.scout is not None and res.merged is not None
    truth = sc.terrain().floor_height
    st = res.scout.error_against(truth)
    assert st.share_within_2sigma >= 0.85 and st.rms_m < 0.5, st
    merged = res.merged
    assert merged.resolution_m == 0.5
    # where the frames reached: far better than the prior's 1.5 m; elsewhere the prior, unchanged in error
    seen = np.isfinite(res.scout.sample(*merged.cell_centres())[0])
    after = merged.error_against(truth, mask=seen)
    before = scout._merge_onto(base, scout.HeightMap.empty(0.0, 0.0, 0.5, 2, 2, "none")).error_against(truth, mask=seen)
    assert after.rms_m < 0.5 * before.rms_m and after.median_sigma_m < 0.75, (after, before)
    assert np.nanmedian(merged.sigma_m[~seen & merged.known()]) == pytest.approx(1.5, abs=0.1)


def test_frames_the_downlink_has_not_listed_whole_are_not_read(tmp_path: Path,
                                                                descent: tuple[Path, Any, PitPrior]) -> None:
    """CFDP writes a file in place as it arrives: with the receiver's received.txt beside them, a
    sidecar or an image it does not list is still arriving and is left for the next build."""
    import shutil

    d, sc, prior = descent
    for p in d.iterdir():
        shutil.copy(p, tmp_path / p.name)
    # sidecars 0..3 whole, but image 3 still coming; the sidecars 10..12 whole, their images never came
    listed = [f"cam0_{n:06d}.json" for n in (0, 1, 2, 3, 10, 11, 12)] + [f"cam0_{n:06d}.jpg" for n in (0, 1, 2)]
    (tmp_path / "received.txt").write_text("".join(f"{n} {(tmp_path / n).stat().st_size}\n" for n in listed))
    res = scout.build(tmp_path, FLIGHT, sc.prior_height_map(), prior)
    assert res.still_arriving == 4 and res.frames == 3 and res.posed == 3, res.summary()
    assert "4 frames still arriving (not in received.txt)" in res.summary()
    (tmp_path / "received.txt").write_text("")  # the list exists and names nothing yet
    res = scout.build(tmp_path, FLIGHT, sc.prior_height_map(), prior)
    assert res.still_arriving == 7 and res.frames == 0 and res.scout is None, res.summary()


def test_a_flight_at_another_heading_puts_the_same_frames_elsewhere_in_the_map(
    descent: tuple[Path, Any, PitPrior]
) -> None:
    d, _sc, _prior = descent
    f = scout.parse_sidecar(d / "cam0_000001.json")
    turned = scout.Flight(**{**FLIGHT.__dict__, "heading_rad": 0.3})
    a, b = scout.camera_pose(f, FLIGHT), scout.camera_pose(f, turned)
    assert a is not None and b is not None
    c, s = math.cos(0.3), math.sin(0.3)
    assert b.position_m == pytest.approx([c * a.position_m[0], s * a.position_m[0], a.position_m[2]])
    assert scout.camera_pose(scout.parse_sidecar(d / "cam0_000011.json"), FLIGHT) is None  # in the burn
    assert scout.camera_pose(scout.parse_sidecar(d / "cam0_000010.json"), FLIGHT) is None  # in the tube


@pytest.mark.parametrize("change, words", [
    ({"format": 2}, "format"),
    ({"image": "cam0_000099.jpg"}, "same number"),
    ({"bot_id": "one"}, "bot_id"),
    ({"attitude_wxyz": [1.0, 1.0, 0.0, 0.0]}, "unit quaternion"),
    ({"attitude_sigma_rad": None}, "come together"),
    ({"extra": 1}, "keys"),
])
def test_a_hostile_sidecar_is_refused_naming_the_field(tmp_path: Path, change: dict, words: str) -> None:
    p = tmp_path / "cam0_000003.json"
    text = json.dumps(_sidecar(3, 5.0, [1.0, 0.0, 0.0, 0.0]) | change)
    p.write_text(text.replace("Infinity", "1e999"))
    with pytest.raises(scout.ScoutError, match=words):
        scout.parse_sidecar(p)


def test_garbage_and_oversized_sidecars_are_refused_and_the_build_says_so(tmp_path: Path,
                                                                          descent: tuple[Path, Any, PitPrior]) -> None:
    _d, sc, prior = descent
    (tmp_path / "cam0_000001.json").write_bytes(b"\xff\xfe not json")
    (tmp_path / "cam0_000002.json").write_text("{" + " " * 5000 + "}")
    with pytest.raises(scout.ScoutError, match=r"cam0_000001\.json: not JSON"):
        scout.parse_sidecar(tmp_path / "cam0_000001.json")
    res = scout.build(tmp_path, FLIGHT, sc.prior_height_map(), prior)
    assert res.scout is None and res.merged is None and len(res.rejected_files) == 2
    assert "2 sidecars refused" in res.summary() and any("cam0_000002.json" in r for r in res.rejected_files)
