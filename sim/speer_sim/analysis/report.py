"""The review as PNG plots and one self-contained HTML page (images inlined as base64)."""

from __future__ import annotations

import base64
import html
import io
import json
import math
from typing import Any

import numpy as np

from speer_sim.analysis.review import Review


def plot_png(r: Review) -> bytes:
    """|specific force| and |rate| from separation, with the plan's and the bot's events; the flight
    the IMU reconstructs in the launch plane, with the plan's target and (sim) the true touchdown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10, 9))
    grid = fig.add_gridspec(3, 1, height_ratios=(1, 1, 1.2))
    ax1 = fig.add_subplot(grid[0])
    ax2 = fig.add_subplot(grid[1], sharex=ax1)
    ax3 = fig.add_subplot(grid[2])
    s = r.series
    if "imu_t" in s:
        ax1.plot(s["imu_t"], s["imu_a"], lw=0.6, label="|f| replayed IMU (full rate)")
        ax2.plot(s["imu_t"], s["imu_w"], lw=0.6, label="|w| replayed IMU")
    if "raw_t" in s:
        ax1.plot(s["raw_t"], s["raw_a"], ".", ms=2, label="|f| bot stream (50 Hz)")
    marks = [(r.plan.get("ignition_time_s"), "plan ignition", "g"),
             (r.truth.get("thrust_onset_time_s"), "thrust onset", "r"),
             (r.truth.get("touchdown_time_s"), "touchdown", "k"), (r.replay.get("ignition_time_s"), "replay fire", "m")]
    for ax in (ax1, ax2):
        for t, label, c in marks:
            if t is not None and math.isfinite(t):
                ax.axvline(t, color=c, lw=0.8, ls="--", label=label if ax is ax1 else None)
        for tr in r.bot.get("transitions", []):
            if math.isfinite(tr["t_s"]) and tr["t_s"] > -30:
                ax.axvline(tr["t_s"], color="0.7", lw=0.5)
    ax1.set_ylabel("specific force (m/s^2)")
    ax2.set_ylabel("body rate (rad/s)")
    ax2.set_xlabel("time from separation (s)")
    ax1.set_yscale("symlog", linthresh=10.0)
    ax1.legend(fontsize=7, ncol=3)
    ax1.set_title(f"{r.recording}: t = 0 at {r.t0_source}", fontsize=8)
    _path(ax3, r)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


def _path(ax: Any, r: Review) -> None:
    s, rc = r.series, r.reconstruction
    if "recon_x" in s:
        ax.plot(s["recon_x"], s["recon_z"], lw=1.0, label="reconstructed from the IMU and the measured exit speed")
    site = r.plan.get("site_launch_frame_m")
    if site is not None:
        ax.plot(site[0], site[2], "g+", ms=12, label="the plan's target")
    if rc.get("touchdown"):
        p, sig = rc["touchdown_position_m"], rc["touchdown_position_sigma_m"]
        ax.errorbar(p[0], p[2], xerr=sig[0], yerr=sig[2], fmt="bo", ms=4, capsize=3,
                    label="reconstructed touchdown (1 sigma)")
    true_p = r.truth.get("touchdown_position_launch_m")
    if true_p is not None:
        ax.plot(true_p[0], true_p[2], "kx", ms=8, label="true touchdown (sim)")
    ax.set_xlabel("x toward the pit (m, launch frame)")
    ax.set_ylabel("z (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)
    if not rc.get("done"):
        ax.set_title(f"no reconstruction: {rc.get('why', '')}", fontsize=8)


def _table(d: dict[str, Any]) -> str:
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>"
                   for k, v in d.items() if not str(k).startswith("_"))
    return f"<table>{rows}</table>"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else "-"
    if isinstance(v, (list, dict)):
        return json.dumps(v, default=lambda x: None if isinstance(x, float) and not math.isfinite(x) else str(x))[:400]
    return str(v)


def html_page(r: Review, png: bytes) -> str:
    img = base64.b64encode(png).decode()
    colour = {"ok": "#2a2", "warn": "#c80", "error": "#c22"}
    findings = "".join(f"<li style='color:{colour.get(f.level, '#000')}'><b>{html.escape(f.level)}</b> "
                       f"{html.escape(f.topic)}: {html.escape(f.text)}</li>" for f in r.findings)
    missing = "".join(f"<li>{html.escape(m)}</li>" for m in r.missing) or "<li>nothing</li>"
    steps = "".join(f"<tr><td>{html.escape(s['phase'])}</td><td>{s['t_s']:.2f}</td>"
                    f"<td>{s.get('duration_s', float('nan')):.2f}</td><td>{html.escape(s['detail'])}</td></tr>"
                    for s in r.steps)
    trs = "".join(f"<tr><td>{t['t_s']:.4f}</td><td>{html.escape(t['state'])}</td>"
                  f"<td>{html.escape(t['reason'])}</td></tr>" for t in r.bot.get("transitions", []))
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>SPEER flight review</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left}}</style></head><body>
<h1>Flight review</h1><p>{html.escape(r.recording)}; time zero: {html.escape(r.t0_source)}</p>
<h2>Findings</h2><ul>{findings}</ul><h2>Missing</h2><ul>{missing}</ul>
<img src="data:image/png;base64,{img}" style="width:100%">
<h2>Plan</h2>{_table(r.plan)}<h2>Measured</h2>{_table(r.measured)}<h2>Truth (sim)</h2>{_table(r.truth)}
<h2>Replay</h2>{_table({k: v for k, v in r.replay.items() if k != 'transitions'})}
<h2>Reconstruction (IMU and measured exit speed)</h2>{_table(r.reconstruction)}
<h2>Bot transitions (s from separation)</h2><table>{trs}</table>
<h2>Steps</h2><table><tr><th>phase</th><th>t (s)</th><th>duration (s)</th><th>detail</th></tr>{steps}</table>
<h2>Link</h2>{_table(r.link)}</body></html>"""


def finite_series(r: Review) -> dict[str, int]:
    return {k: int(np.size(v)) for k, v in r.series.items()}
