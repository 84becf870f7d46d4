"""The world's air: density, viscosity and wind at a height, and the aerodynamic force on the bot.

Independent of the solver's own air model (speer_launcher/flight_dynamics/air.py): a modelling slip in
one must show up as a miss in the other, never cancel.

Bodies and their atmospheres (scenario keys `body`, `atmosphere`, `site_elevation_m`, `temperature_c`):
- moon, `none`: no air. The flight integrates without any aerodynamic term (the same arithmetic as
  before air existed: dynamics/flight.py takes no aero object at all).
- earth, `isa`: the ICAO standard atmosphere (the `ambiance` package) at site_elevation_m + height,
  offset by dT = temperature_c - T_ISA(site_elevation_m) at every height (ISA + dT, the usual
  hot/cold-day model): pressure is the ISA's at the geometric height, T = T_ISA + dT, density from the
  ideal gas law rho = p / (R T), viscosity from Sutherland's law at T, both with ambiance's ICAO
  constants. temperature_c omitted: the standard day (dT = 0). Valid where ambiance is,
  -5004..81020 m.
- mars, `mars_glenn`: NASA Glenn Research Center's Mars atmosphere model (curve fit to the Mars Global
  Surveyor's April 1996 data, https://www.grc.nasa.gov/www/k-12/airplane/atmosmrm.html), h above the
  areoid: T = -31 - 0.000998 h (C) for h < 7000 m, T = -23.4 - 0.00222 h above;
  p = 0.699 exp(-0.00009 h) kPa; rho = p / (0.1921 (T + 273.1)). temperature_c, if given, shifts T as on
  Earth (pressure kept). Viscosity: CO2 by Sutherland's law, mu0 = 1.370e-5 Pa s at 273 K, S = 222 K
  (White, Viscous Fluid Flow, 3rd ed., Table 1-2). Accepted for -8500..30000 m (Hellas floor to well
  above Olympus Mons' flanks; the fit itself was made over the lower atmosphere).

Drag on the sphere: F = -0.5 rho Cd A |v_rel| v_rel, v_rel = v - wind, A = pi r^2. Cd = its per-run
scale x the smooth-sphere mean at the run's Reynolds number Re = rho |v_rel| 2r / mu, from Morrison's
correlation (F. A. Morrison, An Introduction to Fluid Mechanics, Cambridge 2013, eq. 8.83, "data
correlation for flow past a sphere", valid to Re = 1e6):
  Cd = 24/Re + 2.6 (Re/5) / (1 + (Re/5)^1.52) + 0.411 (Re/263000)^-7.94 / (1 + (Re/263000)^-8)
       + 0.25 (Re/1e6) / (1 + Re/1e6).
An 8 cm sphere at 10-30 m/s in Earth air is at Re 5e4-1.6e5, subcritical (Cd 0.43-0.47), just below
the drag crisis (Cd falls to ~0.1 over Re 2-4e5). The per-run scale is 1 + drag_cd_rel z (noise.py,
10 % 1 sigma by default): the bot's seams and surface are not a polished sphere, and Achenbach (1974,
J. Fluid Mech. 65, 113) measured that a relative roughness of 1.25e-3 moves the crisis down to Re ~1e5,
inside our range, so a real bot's Cd is known to no better than that until it is measured in a tunnel
(a scenario may raise the scatter). On Mars (rho ~0.01-0.02) Re is 1e3-5e3: Cd ~0.4, no crisis.

Magnus lift: F = 0.5 rho C_L A |v_rel|^2 (w_hat x v_rel_hat), with the spin parameter S = |w| r / |v_rel|
and the bilinear fit of Sawicki, Hubbard & Stronge (2003, Am. J. Phys. 71, 1152):
C_L = 1.5 S for S < 0.1, 0.09 + 0.6 S above (a seamed ball; for a smooth sphere near the crisis even
the sign can invert, Kim et al. 2014, J. Fluids Struct. 47). It is included, not neglected: the bot
spins at 4-17 rad/s, S = 0.01-0.07 at 10 m/s and > 0.2 as the burn slows it; at 20 m/s and 10 rad/s
in Earth air the lift is 0.02 N (2 % of the drag), about 0.1 m of sideways drift over a 3 s flight.
Torques (spin decay) are not modelled: their time constant for a 1 kg sphere is minutes.

Wind (Earth; scenario `wind:`): a mean vector (terrain frame, REP 103: x toward the pit, z up) plus
gusts, a first-order Gauss-Markov process per axis (the Dryden spectrum's first-order form) with 1
sigma gust_sigma_mps horizontally and 0.54 of it vertically (MIL-F-8785C low-altitude ratio
sigma_w / sigma_u at 15 m) and correlation time gust_tau_s; drawn per run on a 50 ms grid, exactly
discretised (w_k+1 = w_k e^-dt/tau + sigma sqrt(1 - e^-2dt/tau) n_k, w_0 from the stationary law),
linear between samples. The same wind at every height: a pit's shelter is not modelled.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from speer_common.validation import FieldError, number

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

BODIES = ("moon", "earth", "mars")
ATMOSPHERES = ("none", "isa", "mars_glenn")
BODY_ATMOSPHERES = {"moon": ("none",), "earth": ("isa", "none"), "mars": ("mars_glenn", "none")}
DEFAULT_ATMOSPHERE = {"moon": "none", "earth": "isa", "mars": "mars_glenn"}
ELEVATION_RANGE_M = {"isa": (-5004.0, 81020.0), "mars_glenn": (-8500.0, 30000.0), "none": (-math.inf, math.inf)}
TEMPERATURE_RANGE_C = (-130.0, 60.0)  # a Martian night to a Death Valley afternoon

# NASA Glenn's Mars fit (module doc)
GLENN_P0_KPA, GLENN_P_SCALE_PER_M = 0.699, 0.00009
GLENN_R = 0.1921  # kJ/(kg K) as the fit writes it: rho = p[kPa] / (0.1921 T[K])
# CO2, Sutherland (White, Viscous Fluid Flow, Table 1-2)
CO2_MU0_PAS, CO2_T0_K, CO2_S_K = 1.370e-5, 273.0, 222.0
VERTICAL_GUST_RATIO = 0.54  # MIL-F-8785C: sigma_w / sigma_u at ~15 m above ground
GUST_GRID_S = 0.05
TABLE_SPAN_M, TABLE_STEP_M = 2000.0, 1.0  # density/viscosity tabulated this far around the site


@dataclass(frozen=True)
class Wind:
    mean_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma_mps: float = 0.0
    gust_tau_s: float = 5.0  # Dryden L_u ~95 m at 15 m height over a 5-20 m/s mean wind: 5-20 s

    @property
    def calm(self) -> bool:
        return self.gust_sigma_mps == 0.0 and not any(self.mean_mps)


def wind_from_mapping(data: Any, key: str = "wind") -> Wind:
    """`{mean_mps: [x, y, z]}` or `{speed_mps, toward_deg}` (toward: azimuth the air moves to, from +x
    counterclockwise), with gust_sigma_mps and gust_tau_s; FieldError names the field and the value."""
    if data is None:
        return Wind()
    if not isinstance(data, Mapping):
        raise FieldError(key, f"must be a mapping, got {data!r}")
    allowed = {"mean_mps", "speed_mps", "toward_deg", "gust_sigma_mps", "gust_tau_s"}
    for k in data:
        if k not in allowed:
            raise FieldError(f"{key}.{k}", f"unknown field (allowed: {', '.join(sorted(allowed))})")
    if "mean_mps" in data and ("speed_mps" in data or "toward_deg" in data):
        raise FieldError(f"{key}.mean_mps", "give mean_mps or speed_mps/toward_deg, not both")
    if "mean_mps" in data:
        m = data["mean_mps"]
        if not isinstance(m, list | tuple) or len(m) != 3:
            raise FieldError(f"{key}.mean_mps", f"must be [x, y, z] in m/s, got {m!r}")
        mean = tuple(number(f"{key}.mean_mps[{i}]", v) for i, v in enumerate(m))
    else:
        speed = number(f"{key}.speed_mps", data.get("speed_mps", 0.0), non_negative=True)
        toward = math.radians(number(f"{key}.toward_deg", data.get("toward_deg", 0.0)))
        mean = (speed * math.cos(toward), speed * math.sin(toward), 0.0)
    sigma = number(f"{key}.gust_sigma_mps", data.get("gust_sigma_mps", 0.0), non_negative=True)
    tau = number(f"{key}.gust_tau_s", data.get("gust_tau_s", Wind.gust_tau_s), positive=True)
    for name, v in (("mean_mps", max(abs(x) for x in mean)), ("gust_sigma_mps", sigma)):
        if v > 60.0:  # beyond a hurricane: no field test flies in it
            raise FieldError(f"{key}.{name}", f"{v} m/s is beyond any flyable wind (max 60 m/s)")
    return Wind((float(mean[0]), float(mean[1]), float(mean[2])), sigma, tau)


@dataclass(frozen=True)
class Atmosphere:
    """The air of one site: kind in ATMOSPHERES, the site's elevation (Earth: above mean sea level,
    Mars: above the areoid), its air temperature there (None: the model's own) and the wind."""

    kind: str = "none"
    site_elevation_m: float = 0.0
    temperature_c: float | None = None
    wind: Wind = field(default_factory=Wind)

    def __post_init__(self) -> None:
        if self.kind not in ATMOSPHERES:
            raise FieldError("atmosphere", f"unknown atmosphere {self.kind!r} (known: {', '.join(ATMOSPHERES)})")
        lo, hi = ELEVATION_RANGE_M[self.kind]
        if not lo <= number("site_elevation_m", self.site_elevation_m) <= hi:
            raise FieldError("site_elevation_m",
                             f"{self.site_elevation_m} m is outside the {self.kind} model's range {lo:g}..{hi:g} m")
        if self.temperature_c is not None:
            t = number("temperature_c", self.temperature_c)
            if not TEMPERATURE_RANGE_C[0] <= t <= TEMPERATURE_RANGE_C[1]:
                lo_c, hi_c = TEMPERATURE_RANGE_C
                raise FieldError("temperature_c", f"{t} C is outside {lo_c:g}..{hi_c:g} C")
        if self.kind == "none" and not self.wind.calm:
            raise FieldError("wind", "wind without an atmosphere (set atmosphere: isa or mars_glenn)")

    @property
    def present(self) -> bool:
        return self.kind != "none"

    def _temperature_k(self, elevation_m: FloatArray) -> FloatArray:
        if self.kind == "isa":
            import ambiance  # on first use: it imports scipy.optimize (~0.6 s), which a vacuum never needs

            t = np.asarray(ambiance.Atmosphere(elevation_m).temperature, dtype=float)
            t_site = float(ambiance.Atmosphere(self.site_elevation_m).temperature[0])
        else:
            t = _glenn_t_c(elevation_m) + 273.1
            t_site = float(_glenn_t_c(np.array([self.site_elevation_m]))[0]) + 273.1
        dt = 0.0 if self.temperature_c is None else self.temperature_c + 273.15 - t_site
        return t + dt

    def properties(self, height_m: FloatArray | float) -> tuple[FloatArray, FloatArray]:
        """(density kg/m^3, dynamic viscosity Pa s) at heights above the site (terrain z)."""
        h = np.atleast_1d(np.asarray(height_m, dtype=float))
        if self.kind == "none":
            return np.zeros_like(h), np.zeros_like(h)
        elev = self.site_elevation_m + h
        lo, hi = ELEVATION_RANGE_M[self.kind]
        if np.any(elev < lo) or np.any(elev > hi):
            raise FieldError("site_elevation_m", f"heights {elev.min():.0f}..{elev.max():.0f} m leave the "
                             f"{self.kind} model's range {lo:g}..{hi:g} m")
        t = self._temperature_k(elev)
        if self.kind == "isa":
            import ambiance

            c = ambiance.CONST
            p = np.asarray(ambiance.Atmosphere(elev).pressure, dtype=float)
            rho = p / (c.R * t)
            mu = c.beta_s * t**1.5 / (t + c.S)
        else:
            p_kpa = GLENN_P0_KPA * np.exp(-GLENN_P_SCALE_PER_M * elev)
            rho = p_kpa / (GLENN_R * t)
            mu = CO2_MU0_PAS * (t / CO2_T0_K) ** 1.5 * (CO2_T0_K + CO2_S_K) / (t + CO2_S_K)
        if np.any(rho <= 0.0) or np.any(t <= 0.0):
            raise FieldError("temperature_c", f"{self.temperature_c} C gives a non-physical air (T <= 0 K)")
        return rho, mu


def _glenn_t_c(elev: FloatArray) -> FloatArray:
    return np.where(elev < 7000.0, -31.0 - 0.000998 * elev, -23.4 - 0.00222 * elev)


def sphere_cd(re: FloatArray) -> FloatArray:
    """Morrison's (2013) smooth-sphere drag correlation, Re > 0 (module doc)."""
    re = np.maximum(np.asarray(re, dtype=float), 1e-9)
    x = re / 5.0
    y = re / 263000.0
    return (24.0 / re + 2.6 * x / (1.0 + x**1.52) + 0.411 * y**-7.94 / (1.0 + y**-8.0)
            + 0.25 * (re / 1e6) / (1.0 + re / 1e6))


def lift_coefficient(spin_parameter: FloatArray) -> FloatArray:
    """Sawicki, Hubbard & Stronge (2003): C_L = 1.5 S below S = 0.1, 0.09 + 0.6 S above."""
    s = np.asarray(spin_parameter, dtype=float)
    return np.where(s < 0.1, 1.5 * s, 0.09 + 0.6 * s)


@dataclass
class AeroDraws:
    """Per-run draws (N,): the drag-coefficient scale, and gust samples (N, K, 3) on GUST_GRID_S
    (None: no gusts)."""

    cd_scale: FloatArray
    gusts: FloatArray | None = None

    @classmethod
    def nominal(cls, n: int) -> AeroDraws:
        return cls(np.ones(n))

    @classmethod
    def draw(cls, cd_rel: float, wind: Wind, n: int, rng: np.random.Generator, horizon_s: float) -> AeroDraws:
        # a 6-sigma low draw at the widest scatter (50 %) must still be a drag
        cd = np.maximum(1.0 + cd_rel * rng.standard_normal(n), 0.05)
        if wind.gust_sigma_mps == 0.0:
            return cls(cd)
        k = math.ceil(horizon_s / GUST_GRID_S) + 2
        sig = wind.gust_sigma_mps * np.array([1.0, 1.0, VERTICAL_GUST_RATIO])
        a = math.exp(-GUST_GRID_S / wind.gust_tau_s)
        b = math.sqrt(1.0 - a * a)
        z = rng.standard_normal((n, k, 3)) * sig
        g = np.empty((n, k, 3))
        g[:, 0] = z[:, 0]
        for j in range(1, k):
            g[:, j] = a * g[:, j - 1] + b * z[:, j]
        return cls(cd, g)

    def select(self, idx: IntArray | slice) -> AeroDraws:
        return AeroDraws(self.cd_scale[idx], None if self.gusts is None else self.gusts[idx])


class Aero:
    """The aerodynamic acceleration of N spheres of radius_m in one atmosphere (flight.py's aero).

    acceleration(idx, t, p, v, w_i, m): runs idx at flight times t (K,), positions and velocities
    (K, 3) in the terrain frame, inertial spin vectors w_i (K, 3), masses (K,) -> (K, 3) m/s^2."""

    def __init__(
        self,
        atmosphere: Atmosphere,
        radius_m: float,
        draws: AeroDraws,
        *,
        cd_of_re: Callable[[FloatArray], FloatArray] = sphere_cd,
        magnus: bool = True,
    ) -> None:
        if not atmosphere.present:
            raise ValueError("no atmosphere: fly without an aero model")
        self.atmosphere = atmosphere
        self.r = float(radius_m)
        self.area = math.pi * self.r * self.r
        self.draws = draws
        self.cd_of_re = cd_of_re
        self.magnus = magnus
        self.mean_wind = np.array(atmosphere.wind.mean_mps, dtype=float)
        self._h = np.arange(-TABLE_SPAN_M, TABLE_SPAN_M + TABLE_STEP_M / 2, TABLE_STEP_M)
        lo, hi = ELEVATION_RANGE_M[atmosphere.kind]
        self._h = self._h[(atmosphere.site_elevation_m + self._h >= lo) & (atmosphere.site_elevation_m + self._h <= hi)]
        self._rho, self._mu = atmosphere.properties(self._h)

    def wind(self, idx: IntArray, t: FloatArray) -> FloatArray:
        """Wind (K, 3) for runs idx at times t: the mean plus each run's gust, linear on its grid."""
        g = self.draws.gusts
        if g is None:
            return np.broadcast_to(self.mean_wind, (np.size(t), 3))
        u = np.clip(np.asarray(t, dtype=float) / GUST_GRID_S, 0.0, g.shape[1] - 1.000001)
        j = np.floor(u).astype(np.intp)
        f = (u - j)[:, None]
        rows = g[idx]
        k = np.arange(np.size(t))
        return self.mean_wind + (1.0 - f) * rows[k, j] + f * rows[k, j + 1]

    def acceleration(
        self, idx: IntArray, t: FloatArray, p: FloatArray, v: FloatArray, w_i: FloatArray, m: FloatArray
    ) -> FloatArray:
        rho = np.interp(p[:, 2], self._h, self._rho)
        mu = np.interp(p[:, 2], self._h, self._mu)
        vr = v - self.wind(idx, t)
        speed = np.linalg.norm(vr, axis=-1)
        re = rho * speed * (2.0 * self.r) / mu
        cd = self.draws.cd_scale[idx] * self.cd_of_re(re)
        q = 0.5 * rho * self.area / m  # dynamic pressure per |v|^2, per unit mass
        acc = -(q * cd * speed)[:, None] * vr
        if self.magnus:
            wn = np.linalg.norm(w_i, axis=-1)
            with np.errstate(invalid="ignore", divide="ignore"):
                s = np.where(speed > 0.0, wn * self.r / np.where(speed > 0.0, speed, 1.0), 0.0)
                wxv = np.cross(w_i, vr)
                # |v|^2 (w_hat x v_hat) = |v| (w x v) / |w|
                unit = np.where((wn > 0.0)[:, None], wxv / np.where(wn > 0.0, wn, 1.0)[:, None], 0.0)
            acc = acc + (q * lift_coefficient(s) * speed)[:, None] * unit
        return acc
