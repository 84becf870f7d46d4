"""`speer calibrate motor TESTS.csv|DIR`: a motor lot from its static fires (calibration/motor_fit.py).
`speer calibrate servo elevation|tilt PAIRS.csv [--patch FILE] [--json]`: an aim servo's angle table.
`speer calibrate wheels SPINUPS.csv [--patch FILE] [--json]`: each wheel's direction, slip and lag.
`speer calibrate sensor-head SPOTS.csv [--patch FILE] [--json]`: the rangefinder beam's alignment.
`speer calibrate spring LAUNCHES.csv [--patch FILE] [--target-sigma S] [--json]`: the spring's
efficiency from bench launches (calibration/spring_fit.py), its 1-sigma, spread, residuals and the
launches a stated 1-sigma needs; --patch writes a reviewed YAML patch (never into config/ itself).

Prints the lot's spread as config/motor_lot.yaml fields (--json: with every firing's own fit);
--eng FILE writes the lot's mean curve as a RASP .eng (header from --like, the rated motor);
--lot FILE writes a motor_lot.yaml: the fitted scatter, the temperature fields kept from the
config's (a static fire at one temperature does not measure them).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from speer_common.motor import load_motor
from speer_common.motor_lot import default_lot
from speer_common.paths import config_dir
from speer_common.validation import InputError
from speer_launcher.calibration.motor_fit import check_finite, fit_lot, read_firings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="what", required=True, metavar="WHAT")
    m = sub.add_parser("motor", help="fit a motor lot from thrust-stand logs (time s, force N; t = 0: igniter on)")
    m.add_argument("path", help="one CSV per firing, or a folder of them")
    m.add_argument("--like", default="D12", help="the rated motor whose .eng header the fit keeps (default D12)")
    m.add_argument("--name", default=None, help="the fitted motor's name (default <like>_lot)")
    m.add_argument("--eng", default=None, help="write the mean curve here (RASP .eng)")
    m.add_argument("--lot", default=None, help="write a motor_lot.yaml here")
    m.add_argument("--json", action="store_true")
    s = sub.add_parser("spring", help="fit the spring efficiency from bench launches (compression, gate speed)")
    s.add_argument("path", nargs="+", help="CSV: compression_m, exit_speed_mps, elevation_deg [, gravity_mps2, "
                   "note]; or the mission recordings (.mcap), one launch each")
    s.add_argument("--patch", default=None, help="write the reviewed YAML patch here (not inside config/)")
    s.add_argument("--target-sigma", type=float, default=0.005,
                   help="the 1-sigma on the efficiency to size the campaign for (default %(default)s)")
    s.add_argument("--json", action="store_true")
    w = sub.add_parser("wheels", help="each spin wheel's direction, slip and lag from spin-ups with the bot's gyro")
    w.add_argument("path", help="CSV: t_s, wheel0_cmd_radps, wheel1_cmd_radps, gyro_x/y/z_radps; or a mission "
                   "recording (.mcap): its spin-up")
    w.add_argument("--patch", default=None, help="write the reviewed YAML patch here (not inside config/)")
    w.add_argument("--json", action="store_true")
    h = sub.add_parser("sensor-head", help="the rangefinder's beam alignment from its spot in the camera's image")
    h.add_argument("path", help="CSV: range_m, u_px, v_px, pan_deg, tilt_deg, width_px, height_px [, note]; or a "
                   "bench recording (.mcap): the camera's frames of the spot on a card at several ranges, the head "
                   "held at --pan-deg/--tilt-deg")
    h.add_argument("--pan-deg", type=float, default=None, help="recording: the head's pan (default: its survey pan)")
    h.add_argument("--tilt-deg", type=float, default=None, help="recording: the head's tilt (default: its survey tilt)")
    h.add_argument("--patch", default=None, help="write the reviewed YAML patch here (not inside config/)")
    h.add_argument("--json", action="store_true")
    v = sub.add_parser("servo", help="an aim servo's angle table from measured pulse/angle pairs")
    v.add_argument("servo", choices=("elevation", "tilt", "latch"), help="the table to fit (config/aim.yaml); "
                   "latch: its closed and open pulses (--closed-deg, --open-deg) from the measured table")
    v.add_argument("--closed-deg", type=float, default=None, help="latch: the arm's angle that holds the bot")
    v.add_argument("--open-deg", type=float, default=None, help="latch: the arm's angle that releases it")
    v.add_argument("path", nargs="+", help="CSV: pulse_us, angle_deg [, note]; repeat a pulse to measure "
                   "repeatability; or (elevation) mission recordings (.mcap), one launch each at >= 3 elevations: "
                   "the bot's accelerometer at rest in the tube is the inclinometer")
    v.add_argument("--gravity", type=float, default=None,
                   help="recordings: local gravity, m/s^2 (default: the plans', which must agree)")
    v.add_argument("--patch", default=None, help="write the reviewed YAML patch here (not inside config/)")
    v.add_argument("--json", action="store_true")


def run(args: argparse.Namespace) -> int:
    verbs = {"spring": run_spring, "servo": run_servo, "wheels": run_wheels, "sensor-head": run_head}
    return verbs.get(args.what, run_motor)(args)


def _patch_dest(patch: str) -> Path:
    dest = Path(patch).resolve()
    if dest.is_relative_to(config_dir().resolve()):
        raise InputError(f"--patch {patch} is inside config/: the patch is for review, not applied")
    return dest


def _write_atomic(dest: Path, text: str) -> None:
    tmp = dest.with_suffix(dest.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(dest)


Fitted = tuple[str, dict[str, Any], list[str]]  # the patch's text, the --json document, the text lines


def _report(verb: str, args: argparse.Namespace, compute: Callable[[], Fitted]) -> int:
    """What every fitting verb does after its fit: refuse with the reason (exit 2, nothing written),
    write the reviewed patch where asked (never inside config/), print JSON or text."""
    try:
        patch, out, lines = compute()
        dest = _patch_dest(args.patch) if args.patch else None
    except (InputError, OSError, KeyError) as exc:
        print(f"speer calibrate {verb}: {exc}", file=sys.stderr)
        return 2
    if dest is not None:
        _write_atomic(dest, patch)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print("\n".join(lines))
        if dest is not None:
            print(f"  patch: {args.patch}")
    return 0


def run_wheels(args: argparse.Namespace) -> int:
    from speer_common.config_files import load_bot, load_launcher, read_yaml
    from speer_launcher.calibration import wheel_fit

    def compute() -> Fitted:
        ratio = wheel_fit.check_ratio(load_launcher(config_dir() / "launcher.yaml").wheel_radius_m,
                                      load_bot(config_dir() / "bot.yaml").radius_m)
        log = wheel_fit.log_from_recording(args.path) if args.path.endswith(".mcap") else wheel_fit.read_log(args.path)
        fits = [wheel_fit.fit_wheel(log, k, ratio) for k in (0, 1)]
        was = list(read_yaml(config_dir() / "spin.yaml")["spin"]["ros__parameters"]["wheel_directions"])
        lines = []
        for f in fits:
            lag = (f"lag not resolved ({f.lag_s * 1e3:.0f} ms at the scan's bound: the commands need a step, "
                   "and the rates a stamp at measurement)" if f.lag_at_bound else f"lag {f.lag_s * 1e3:.0f} ms")
            lines.append(f"wheel {f.wheel}: direction {f.direction:+d} (config {was[f.wheel]:+d}), slip "
                         f"{f.slip:+.3f}, {lag}, residual {f.residual_rms_radps:.3f} rad/s rms")
        out = {"wheels": [f.__dict__ for f in fits], "directions_were": was}
        return wheel_fit.patch_yaml(fits, args.path, was), out, lines

    return _report("wheels", args, compute)


def run_head(args: argparse.Namespace) -> int:
    import math

    from speer_common.sensor_head import load_sensor_head
    from speer_launcher.calibration import head_fit

    def compute() -> Fitted:
        head = load_sensor_head()
        extra: dict[str, Any] = {}
        if args.path.endswith(".mcap"):
            pan = math.radians(args.pan_deg) if args.pan_deg is not None else head.survey_pan_rad
            tilt = math.radians(args.tilt_deg) if args.tilt_deg is not None else head.survey_tilt_rad
            got = head_fit.spots_from_recording(args.path, pan, tilt)
            spots = got.spots
            extra = {"frames": got.frames, "frames_skipped": got.skipped, "pan_deg": math.degrees(pan),
                     "tilt_deg": math.degrees(tilt)}
        else:
            spots = head_fit.read_spots(args.path)
        fit = head_fit.fit(head, spots)
        was = head.rangefinder_alignment_rad
        out = {"rangefinder_alignment_rad": [fit.yaw_rad, fit.pitch_rad], "sigma_rad": list(fit.sigma_rad),
               "was": list(was), "residual_rms_px": fit.residual_rms_px, "residual_max_px": fit.residual_max_px,
               "spots": fit.n, **extra}
        line = (f"rangefinder beam: yaw {math.degrees(fit.yaw_rad):+.3f} +- {math.degrees(fit.sigma_rad[0]):.3f} deg, "
                f"pitch {math.degrees(fit.pitch_rad):+.3f} +- {math.degrees(fit.sigma_rad[1]):.3f} deg off the head "
                f"boresight (was {list(was)}); {fit.n} spots, residual rms {fit.residual_rms_px:.2f} px, max "
                f"{fit.residual_max_px:.2f} px")
        if extra:
            skipped = "".join(f"; {k}: {v}" for k, v in extra["frames_skipped"].items())
            line += (f"; {fit.n} of {extra['frames']} frames used at pan {extra['pan_deg']:.2f}, tilt "
                     f"{extra['tilt_deg']:.2f} deg{skipped}")
        return head_fit.patch_yaml(fit, args.path, was), out, [line]

    return _report("sensor-head", args, compute)


def run_servo(args: argparse.Namespace) -> int:
    import math

    from speer_launcher.calibration import servo_fit

    paths = list(args.path)
    recordings = [p for p in paths if p.endswith(".mcap")]

    def from_recordings() -> tuple[Any, Any, dict[str, Any], list[str]]:
        from speer_launcher.calibration import elevation_fit

        if args.servo != "elevation":
            raise InputError(f"{args.servo}: no sensor the graph records measures this servo's angle; give a CSV of "
                             "inclinometer readings")
        if len(recordings) != len(paths):
            raise InputError("give either one CSV or mission recordings (.mcap), not both")
        windows = [elevation_fit.rest_window_from_recording(p) for p in recordings]
        gs = {round(w.gravity_mps2, 6) for w in windows}
        if args.gravity is None and len(gs) != 1:
            raise InputError(f"the recordings' plans disagree on gravity ({sorted(gs)} m/s^2): give --gravity")
        g = float(args.gravity) if args.gravity is not None else windows[0].gravity_mps2
        ef = elevation_fit.fit(windows, g)
        pulse_us = np.array([w.pulse_s * 1e6 for w in windows])
        launches = [{"recording": w.source, "pulse_us": w.pulse_s * 1e6,
                     "commanded_deg": math.degrees(w.commanded_rad), "angle_deg": math.degrees(float(a)),
                     "sigma_deg": math.degrees(float(sd)), "samples": w.samples}
                    for w, a, sd in zip(windows, ef.angle_rad, ef.sigma_rad, strict=True)]
        extra = {"launches": launches, "accel_offset_mps2": [float(v) for v in ef.accel_offset_mps2],
                 "accel_offset_sigma_mps2": [float(v) for v in ef.accel_offset_sigma_mps2],
                 "residual_rms_mps2": ef.residual_rms_mps2, "gravity_mps2": g}
        lines = [f"  {x['pulse_us']:.1f} us: commanded {x['commanded_deg']:.3f} deg, got {x['angle_deg']:.3f} +- "
                 f"{x['sigma_deg']:.3f} deg ({x['samples']} samples at rest, {x['recording']})" for x in launches]
        lines.append("  accelerometer offset (body) " + ", ".join(
            f"{1e3 * v / 9.80665:+.1f}+-{1e3 * s / 9.80665:.1f}" for v, s in
            zip(ef.accel_offset_mps2, ef.accel_offset_sigma_mps2, strict=True)) + f" mg; residual "
            f"{1e3 * ef.residual_rms_mps2:.2f} mm/s^2 rms")
        return pulse_us, np.degrees(ef.angle_rad), extra, lines

    def compute() -> Fitted:
        if recordings:
            pulse_us, angle_deg, extra, detail = from_recordings()
            source = ", ".join(recordings)
        else:
            if len(paths) != 1:
                raise InputError(f"{len(paths)} CSV files: give one (or mission recordings, .mcap)")
            pulse_us, angle_deg = servo_fit.read_pairs(paths[0])
            extra, detail, source = {}, [], paths[0]
        table = servo_fit.fit(pulse_us, angle_deg)
        rep = math.degrees(table.repeat_sigma_rad) if math.isfinite(table.repeat_sigma_rad) else None
        out = {"servo": args.servo, "points": int(table.pulse_s.size), "measurements": table.rows,
               "angle_rad": [float(a) for a in table.angle_rad], "pulse_s": [float(p) for p in table.pulse_s],
               "repeatability_deg": rep, "worst_spread_deg": math.degrees(table.worst_spread_rad),
               "linear_residual_deg": math.degrees(table.linear_residual_rad)}
        line = (f"{args.servo}: {out['points']} points from {table.rows} measurements, "
                f"{math.degrees(table.angle_rad[0]):.2f}..{math.degrees(table.angle_rad[-1]):.2f} deg; repeatability "
                f"{rep if rep is None else round(rep, 3)} deg, worst spread {out['worst_spread_deg']:.2f} deg, off a "
                f"straight line by up to {out['linear_residual_deg']:.2f} deg")
        if args.servo == "latch":
            if args.closed_deg is None or args.open_deg is None:
                raise InputError("latch: give --closed-deg and --open-deg (the mechanism's holding and releasing "
                                 "angles)")
            closed_rad, open_rad = math.radians(args.closed_deg), math.radians(args.open_deg)
            closed, opened = servo_fit.latch_pulses(table, closed_rad, open_rad)
            patch = servo_fit.latch_patch_yaml(table, closed_rad, open_rad, (closed, opened), source)
            extra = {**extra, "latch_closed_pulse_s": closed, "latch_open_pulse_s": opened}
            detail = [*detail, f"  latch: closed {closed * 1e6:.1f} us ({args.closed_deg:g} deg), open "
                      f"{opened * 1e6:.1f} us ({args.open_deg:g} deg)"]
            return patch, {**out, **extra}, [line, *detail]
        return servo_fit.patch_yaml(table, args.servo, source), {**out, **extra}, [line, *detail]

    return _report("servo", args, compute)


def run_spring(args: argparse.Namespace) -> int:
    from speer_common.config_files import load_bot, load_launcher
    from speer_launcher.calibration import spring_fit

    def compute() -> Fitted:
        launcher = load_launcher(config_dir() / "launcher.yaml")
        mcaps = [p for p in args.path if p.endswith(".mcap")]
        if mcaps and len(mcaps) != len(args.path):
            raise InputError("give one CSV or mission recordings (.mcap), not both")
        if not mcaps and len(args.path) != 1:
            raise InputError(f"one CSV, got {len(args.path)} files")
        launches = spring_fit.launches_from_recordings(mcaps) if mcaps else spring_fit.read_launches(args.path[0])
        fit = spring_fit.fit(launches, load_bot(config_dir() / "bot.yaml"), launcher)
        patch = spring_fit.patch_yaml(fit, launches.source, launcher.spring_efficiency, args.target_sigma)
        need = fit.launches_for(args.target_sigma)
        out = {"launches": fit.n, "spring_efficiency": fit.efficiency, "sigma": fit.sigma,
               "spread_rel": fit.spread_rel, "was": launcher.spring_efficiency, "launches_for_target": need,
               "target_sigma": args.target_sigma, "residual_mps": [float(r) for r in fit.residual_mps],
               "outlier_rows": fit.outliers}
        r = fit.residual_mps
        lines = [f"spring efficiency {fit.efficiency:.4f} +- {fit.sigma:.4f} (1 sigma) from {fit.n} launches (was "
                 f"{launcher.spring_efficiency:g}); launch-to-launch spread {fit.spread_rel:.2%}; speed residuals rms "
                 f"{float(np.sqrt(np.mean(r * r))) * 1e3:.1f} mm/s, max {float(np.max(np.abs(r))) * 1e3:.1f} mm/s; "
                 f"{need} launches for a 1-sigma of {args.target_sigma:g}"]
        if fit.outliers:
            lines.append(f"  rows beyond {spring_fit.OUTLIER_SIGMA:g} sigma (kept; review them): "
                         f"{', '.join(str(i + 2) for i in fit.outliers)} (CSV lines)")
        return patch, out, lines

    return _report("spring", args, compute)


def run_motor(args: argparse.Namespace) -> int:
    try:
        fit = check_finite(fit_lot(read_firings(args.path)))
        rated = load_motor(args.like, config_dir() / "motors")
    except (InputError, OSError) as exc:
        print(f"speer calibrate motor: {exc}", file=sys.stderr)
        return 2
    name = args.name or f"{rated.name}_lot"
    if args.eng:
        Path(args.eng).write_text(fit.eng(name, rated.diameter_mm, rated.length_mm, rated.delays,
                                          rated.propellant_mass_kg, rated.total_mass_kg, rated.manufacturer))
    lot = {**fit.lot_fields(), "reference_temperature_c": default_lot().reference_temperature_c,
           "burn_rate_temperature_sensitivity_per_k": default_lot().burn_rate_temperature_sensitivity_per_k}
    if args.lot:
        Path(args.lot).write_text(f"# fitted by speer calibrate motor from {len(fit.firings)} firings of "
                                  f"{args.path}; temperature fields kept from config/motor_lot.yaml\n"
                                  + yaml.safe_dump(lot, sort_keys=False))
    out = {"motor": name, "firings": len(fit.firings), "impulse_ns": fit.impulse_ns, "burn_time_s": fit.burn_time_s,
           "rated_impulse_ns": rated.total_impulse_ns, "rated_burn_time_s": rated.burn_time_s, "lot": lot}
    if args.json:
        out["per_firing"] = [{"name": f.name, "impulse_ns": f.impulse_ns, "burn_time_s": f.burn_time_s,
                              "igniter_delay_s": f.onset_s, "peak_n": f.peak_n} for f in fit.firings]
        print(json.dumps(out, indent=2))
    else:
        print(f"{name}: {len(fit.firings)} firings, impulse {fit.impulse_ns:.3f} N*s +- {fit.impulse_rel:.2%} "
              f"(rated {rated.total_impulse_ns:.3f}), burn {fit.burn_time_s:.3f} s +- {fit.burn_time_rel:.2%} "
              f"(rated {rated.burn_time_s:.3f}), correlation {fit.impulse_burn_time_corr:+.2f}, shape "
              f"{fit.shape_rel:.2%}, igniter delay {fit.igniter_delay_s * 1e3:.1f} +- "
              f"{fit.igniter_delay_sigma_s * 1e3:.1f} ms")
    return 0
