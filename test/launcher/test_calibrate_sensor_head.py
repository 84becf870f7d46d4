"""`speer calibrate sensor-head`: the rangefinder beam's (yaw, pitch) on the head recovered from its
spot in the camera's image, made by a head with a known misalignment (the launcher's own geometry,
0.5 px centroid noise), within 3 of the fit's stated sigma; too few spots or a spot off the image
refused; the patch never into config/."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from speer_common.paths import config_dir
from speer_common.plan import InputError
from speer_common.sensor_head import load_sensor_head
from speer_launcher.calibration import head_fit
from speer_launcher.sensing.camera_model import imx219

REPO = Path(__file__).resolve().parents[2]
TRUE = (0.012, -0.007)  # rad: 0.69 deg right, 0.40 deg down


def _spots(tmp: Path, n: int = 12, seed: int = 3, noise_px: float = 0.5) -> Path:
    head = replace(load_sensor_head(), rangefinder_alignment_rad=TRUE)
    rng = np.random.default_rng(seed)
    k = imx219(640, 480)
    rows = ["range_m,u_px,v_px,pan_deg,tilt_deg,width_px,height_px"]
    for i in range(n):
        r = float(np.geomspace(2.0, 30.0, n)[i])
        pan, tilt = math.radians(rng.uniform(-20, 20)), math.radians(rng.uniform(-40, 0))
        p = head.point_from_range(r, pan, tilt)
        u, v = head.project(p, k.fx, k.fy, k.cx, k.cy, pan, tilt) + rng.normal(0, noise_px, 2)
        rows.append(f"{r:.4f},{u:.3f},{v:.3f},{math.degrees(pan):.5f},{math.degrees(tilt):.5f},640,480")
    path = tmp / "spots.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


def test_the_beam_alignment_is_recovered_within_its_sigma(tmp_path: Path) -> None:
    f = head_fit.fit(load_sensor_head(), head_fit.read_spots(_spots(tmp_path)))
    assert abs(f.yaw_rad - TRUE[0]) < 3 * f.sigma_rad[0] + 1e-5
    assert abs(f.pitch_rad - TRUE[1]) < 3 * f.sigma_rad[1] + 1e-5
    assert f.sigma_rad[0] < math.radians(0.05) and f.residual_rms_px < 1.5  # the centroid noise, not the model


@pytest.mark.parametrize(("rows", "why"), [
    (["2.0,320,240,0,-10,640,480", "3.0,321,241,0,-10,640,480"], "at least 3"),
    (["2.0,700,240,0,-10,640,480", "3.0,321,241,0,-10,640,480", "4.0,322,242,0,-10,640,480"], "outside the 640"),
    (["0.05,320,240,0,-10,640,480", "3.0,321,241,0,-10,640,480", "4.0,322,242,0,-10,640,480"], "0.2-120 m"),
])
def test_bad_spot_logs_are_refused(tmp_path: Path, rows: list[str], why: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text("\n".join(["range_m,u_px,v_px,pan_deg,tilt_deg,width_px,height_px", *rows]) + "\n")
    with pytest.raises(InputError) as info:
        head_fit.fit(load_sensor_head(), head_fit.read_spots(p))
    assert why in str(info.value)


def test_the_cli_writes_the_reviewed_patch_and_never_into_config(tmp_path: Path) -> None:
    patch = tmp_path / "head.yaml"

    def cli(*a: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "speer_launcher.cli", "calibrate", "sensor-head", *a],
                              capture_output=True, text=True, cwd=REPO, timeout=60)

    src = _spots(tmp_path)
    p = cli(str(src), "--patch", str(patch), "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    got = yaml.safe_load(patch.read_text())["rangefinder_alignment_rad"]
    np.testing.assert_allclose(got, out["rangefinder_alignment_rad"], atol=1e-6)
    inside = config_dir() / "head.yaml"
    p = cli(str(src), "--patch", str(inside))
    assert p.returncode == 2 and "inside config/" in p.stderr and not inside.exists()


# --- from a bench recording: the spot found in the camera's frames ----------------------------------

def _card(rng: np.random.Generator, w: int = 640, h: int = 480) -> np.ndarray:
    """A lit card: a lamp's gradient, the paper's texture and the sensor's noise (8-bit levels)."""
    yy, xx = np.mgrid[0:h, 0:w]
    return 80.0 + 30.0 * xx / w + 10.0 * yy / h + rng.normal(0.0, 2.0, (h, w))


def _blob(img: np.ndarray, u: float, v: float, amp: float = 120.0, sigma_px: float = 1.6) -> np.ndarray:
    yy, xx = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    return img + amp * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * sigma_px**2))


def _u8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def test_the_spot_is_found_to_a_fraction_of_a_pixel_and_bad_frames_say_why() -> None:
    from speer_launcher.calibration.spot_image import find_spot

    rng = np.random.default_rng(7)
    for u, v in ((100.3, 200.7), (321.5, 240.2), (600.9, 30.4)):
        s = find_spot(_u8(_blob(_card(rng), u, v)))
        assert abs(s.u_px - u) < 0.2 and abs(s.v_px - v) < 0.2 and s.snr > 20, (s, u, v)
    sat = find_spot(_u8(_blob(_card(rng), 250.25, 120.75, amp=600.0)))  # clipped flat top: still centred
    assert abs(sat.u_px - 250.25) < 0.3 and abs(sat.v_px - 120.75) < 0.3
    for frame, why in ((np.zeros((480, 640), np.uint8), "flat frame"),
                       (_u8(_card(rng)), "no spot"),
                       (_u8(_blob(_blob(_card(rng), 100, 100), 400, 300, amp=100.0)), "two spots"),
                       (_u8(_blob(_card(rng), 300, 200, amp=150.0, sigma_px=15.0)), "a lamp")):
        with pytest.raises(InputError, match=why):
            find_spot(frame)


def _bench_recording(path: Path, seed: int = 11) -> dict[str, int]:
    """A card held at 8 ranges (2-30 m), 2 s each, moved for 1 s between; the SF11 at 20 Hz (0.05 m
    noise), the camera at 4 Hz (mono8) at the survey pointing; one hold lit by a lamp, one frame
    with a reflection (refused as two spots), the frames of the moves refused as the range moving."""
    from builtin_interfaces.msg import Time
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image, Range

    head = replace(load_sensor_head(), rangefinder_alignment_rad=TRUE)
    pan, tilt = head.survey_pan_rad, head.survey_tilt_rad
    k = imx219(640, 480)
    rng = np.random.default_rng(seed)
    holds = np.geomspace(2.0, 30.0, 8)
    made = {"lamp": 0, "reflection": 0}

    def stamp(t: float) -> Time:
        return Time(sec=int(t), nanosec=round((t % 1.0) * 1e9))

    with path.open("wb") as fh:
        w = Writer(fh)
        w.start()
        cr = w.register_channel("/launcher/range", "cdr", w.register_schema("sensor_msgs/msg/Range", "ros2msg", b""))
        ci = w.register_channel("/launcher/camera/image_raw", "cdr",
                                w.register_schema("sensor_msgs/msg/Image", "ros2msg", b""))

        def put(ch: int, t: float, m: object) -> None:
            w.add_message(ch, log_time=int(t * 1e9), data=serialize_message(m), publish_time=int(t * 1e9))

        t, prev = 100.0, float(holds[0])
        for i, r in enumerate(holds):
            for j in range(20):  # moving: the range slides from the last hold to this one
                rr = prev + (r - prev) * (j + 1) / 20
                m = Range(range=float(rr + rng.normal(0, 0.05)))
                m.header.stamp = stamp(t + 0.05 * j)
                put(cr, t + 0.05 * j, m)
            for q in range(4):  # the camera sees the moving card too (no steady range: skipped)
                img = Image(height=480, width=640, encoding="mono8", step=640)
                img.header.stamp = stamp(t + 0.25 * q)
                img.data = _u8(_card(rng)).tobytes()
                put(ci, t + 0.25 * q, img)
            t += 1.0
            u, v = head.project(head.point_from_range(float(r), pan, tilt), k.fx, k.fy, k.cx, k.cy, pan, tilt)
            for j in range(40):
                m = Range(range=float(r + rng.normal(0, 0.05)))
                m.header.stamp = stamp(t + 0.05 * j)
                put(cr, t + 0.05 * j, m)
            for q in range(8):
                frame = _blob(_card(rng), u, v)
                if i == 3:  # a lamp on the card at this hold
                    frame = _blob(frame, 100.0, 100.0, amp=200.0, sigma_px=20.0)
                    made["lamp"] += 1
                elif i == 5 and q == 4:
                    frame = _blob(frame, 50.0, 400.0, amp=110.0)
                    made["reflection"] += 1
                img = Image(height=480, width=640, encoding="mono8", step=640)
                img.header.stamp = stamp(t + 0.25 * q)
                img.data = _u8(frame).tobytes()
                put(ci, t + 0.25 * q, img)
            t += 2.0
            prev = float(r)
        w.finish()
    return made


def test_a_bench_recording_gives_the_alignment_within_its_sigma(tmp_path: Path) -> None:
    rec = tmp_path / "bench.mcap"
    made = _bench_recording(rec)
    got = head_fit.spots_from_recording(rec, load_sensor_head().survey_pan_rad, load_sensor_head().survey_tilt_rad)
    assert got.skipped.get("range moving", 0) + got.skipped.get("no spot", 0) >= 8 * 3, got.skipped
    assert got.skipped.get("two spots", 0) == made["reflection"], got.skipped
    assert made["lamp"] == 8  # a lamp's broad glow is the background's: those frames' spots are used, and right
    f = head_fit.fit(load_sensor_head(), got.spots)
    assert abs(f.yaw_rad - TRUE[0]) < 3 * f.sigma_rad[0] + 1e-5
    assert abs(f.pitch_rad - TRUE[1]) < 3 * f.sigma_rad[1] + 1e-5
    assert f.residual_rms_px < 1.0 and f.n >= 40
    # through the CLI, and a recording without the camera refused by name
    p = subprocess.run([sys.executable, "-m", "speer_launcher.cli", "calibrate", "sensor-head", str(rec), "--json"],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["frames"] == 8 * 12 and out["spots"] == f.n and "range moving" in out["frames_skipped"]
    ranges_only = tmp_path / "ranges_only.mcap"
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Range

    with ranges_only.open("wb") as fh:
        w = Writer(fh)
        w.start()
        ch = w.register_channel("/launcher/range", "cdr", w.register_schema("sensor_msgs/msg/Range", "ros2msg", b""))
        w.add_message(ch, log_time=1, data=serialize_message(Range(range=3.0)), publish_time=1)
        w.finish()
    with pytest.raises(InputError, match="/launcher/camera/image_raw"):
        head_fit.spots_from_recording(ranges_only, 0.0, 0.0)
    # the pointing an operator states is checked like a CSV row's: a number inside the head's limits
    for flag, value, why in (("--tilt-deg", "inf", "tilt inf deg outside"), ("--pan-deg", "nan", "pan nan deg"),
                             ("--pan-deg", "1e308", "pan 1e+308 deg outside"), ("--tilt-deg", "45", "tilt 45 deg")):
        p = subprocess.run([sys.executable, "-m", "speer_launcher.cli", "calibrate", "sensor-head", str(rec), flag,
                            value], capture_output=True, text=True, cwd=REPO, timeout=120)
        assert p.returncode == 2 and why in p.stderr, (flag, value, p.stderr[-500:])
