"""`speer calibrate servo`: a servo's angle table from inclinometer readings of a nonlinear linkage
with backlash, accepted by the aim node's own table check; non-monotonic, short or malformed data
refused with the reason; the patch never into config/."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from speer_common.paths import config_dir
from speer_common.plan import InputError
from speer_launcher.aim.core import ServoCalibration
from speer_launcher.calibration import servo_fit

REPO = Path(__file__).resolve().parents[2]


def _true_angle_deg(us: np.ndarray) -> np.ndarray:
    """A linkage that is not linear: 10..80 deg over 1050..1950 us with a 3 deg bow."""
    u = (us - 1050.0) / 900.0
    return 10.0 + 70.0 * u + 12.0 * u * (1.0 - u)


def _readings(tmp: Path, backlash_deg: float = 0.3, noise_deg: float = 0.05, seed: int = 4) -> Path:
    rng = np.random.default_rng(seed)
    rows = ["pulse_us,angle_deg,note"]
    for us in np.linspace(1050, 1950, 10):
        for side in (-1.0, 1.0):  # approached from below and from above
            a = _true_angle_deg(np.array([us]))[0] + side * backlash_deg / 2 + noise_deg * rng.standard_normal()
            rows.append(f"{us:.0f},{a:.3f},{'up' if side < 0 else 'down'}")
    p = tmp / "servo.csv"
    p.write_text("\n".join(rows) + "\n")
    return p


def test_the_table_follows_the_linkage_and_says_its_backlash(tmp_path: Path) -> None:
    t = servo_fit.fit(*servo_fit.read_pairs(_readings(tmp_path)))
    cal = ServoCalibration.build("elevation", t.angle_rad, t.pulse_s)  # the aim node's own check passes
    for us in (1200.0, 1500.0, 1800.0):
        want = math.radians(float(_true_angle_deg(np.array([us]))[0]))
        assert cal.pulse(want) == pytest.approx(us * 1e-6, abs=2e-6)  # within 2 us of the pulse that gives it
    assert math.degrees(t.worst_spread_rad) == pytest.approx(0.3, abs=0.2)  # the backlash shows
    assert 0.1 < math.degrees(t.repeat_sigma_rad) < 0.3
    assert math.degrees(t.linear_residual_rad) > 1.0  # the bow: a straight line would be off by degrees


@pytest.mark.parametrize(("text", "why"), [
    ("pulse_us,angle_deg\n1000,10\n1500,40\n", "at least 3"),
    ("pulse_us,angle_deg\n1000,10\n1500,40\n1700,35\n2000,60\n", "not monotonic"),
    ("pulse,angle_deg\n1000,10\n", "missing column(s) pulse_us"),
    ("pulse_us,angle_rad\n1000,0.1\n", "missing column(s) angle_deg"),
    ("pulse_us,angle_deg\n3000,10\n1500,40\n2000,60\n", "outside the servo range"),
])
def test_bad_readings_are_refused_with_the_reason(tmp_path: Path, text: str, why: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError) as info:
        servo_fit.fit(*servo_fit.read_pairs(p))
    assert why in str(info.value)


def test_the_cli_writes_the_reviewed_patch_and_never_into_config(tmp_path: Path) -> None:
    src = _readings(tmp_path)
    patch = tmp_path / "elev.yaml"

    def cli(*a: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "speer_launcher.cli", "calibrate", "servo", *a],
                              capture_output=True, text=True, cwd=REPO, timeout=60)

    p = cli("elevation", str(src), "--patch", str(patch), "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    params = yaml.safe_load(patch.read_text())["aim"]["ros__parameters"]
    np.testing.assert_allclose(params["elevation_cal_angle_rad"], out["angle_rad"], atol=1e-5)
    np.testing.assert_allclose(params["elevation_cal_pulse_s"], out["pulse_s"], atol=1e-6)
    inside = config_dir() / "elev.yaml"
    p = cli("elevation", str(src), "--patch", str(inside))
    assert p.returncode == 2 and "inside config/" in p.stderr and not inside.exists()


def test_the_latch_gets_its_two_pulses_from_the_measured_table(tmp_path: Path) -> None:
    """The latch has no table in the aim node, only a holding and a releasing pulse: they come from
    the measured table at the mechanism's angles (within 2 us of the linkage's truth), and an angle
    the readings do not cover, or a missing one, is refused."""
    src = _readings(tmp_path)
    patch = tmp_path / "latch.yaml"

    def cli(*a: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "speer_launcher.cli", "calibrate", "servo", "latch", *a],
                              capture_output=True, text=True, cwd=REPO, timeout=60)

    p = cli(str(src), "--closed-deg", "20", "--open-deg", "70", "--patch", str(patch), "--json")
    assert p.returncode == 0, p.stderr
    params = yaml.safe_load(patch.read_text())["aim"]["ros__parameters"]
    us = np.linspace(1050, 1950, 90001)
    for key, deg in (("latch_closed_pulse_s", 20.0), ("latch_open_pulse_s", 70.0)):
        truth_us = float(us[np.argmin(np.abs(_true_angle_deg(us) - deg))])
        assert abs(params[key] * 1e6 - truth_us) < 2.0, (key, params[key], truth_us)
    assert json.loads(p.stdout)["latch_open_pulse_s"] == pytest.approx(params["latch_open_pulse_s"], abs=1e-6)
    far = cli(str(src), "--closed-deg", "5", "--open-deg", "70")
    assert far.returncode == 2 and "outside the measured" in far.stderr, far.stderr
    missing = cli(str(src), "--closed-deg", "20")
    assert missing.returncode == 2 and "--open-deg" in missing.stderr, missing.stderr
