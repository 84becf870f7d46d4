"""The world's air (speer_sim/world/atmosphere.py) against published values and analytic flights, the
scenario loader's refusals, and the Moon's flights unchanged by it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from speer_common.paths import config_dir
from speer_sim.campaign import montecarlo as mc
from speer_sim.dynamics.rigid_body import BodyState, rk4_step_aero
from speer_sim.world import scenario
from speer_sim.world.atmosphere import (
    Aero,
    AeroDraws,
    Atmosphere,
    Wind,
    lift_coefficient,
    sphere_cd,
)

R_BOT = 0.04


def _const_cd(cd: float):  # type: ignore[no-untyped-def]
    return lambda re: np.full(np.shape(re), cd)


def _state(v: list[float], m: float = 1.0, w: list[float] | None = None) -> BodyState:
    return BodyState(np.zeros((1, 3)), np.array([v], float), np.array([[1.0, 0.0, 0.0, 0.0]]),
                     np.array([w or [0.0, 0.0, 0.0]], float), np.array([m]))


def _fly(aero: Aero, s: BodyState, g: float, t_end: float, h: float) -> tuple[BodyState, list[float]]:
    gravity = np.array([0.0, 0.0, -g])
    wi = s.w_b.copy()  # identity attitude: inertial = body rate
    idx = np.zeros(1, dtype=np.intp)
    t = np.zeros(1)
    hs = np.full(1, h)
    speeds = []

    def a(tt, p, v, m):  # type: ignore[no-untyped-def]
        return aero.acceleration(idx, tt, p, v, wi, m)

    for _ in range(round(t_end / h)):
        s = rk4_step_aero(s, t, hs, gravity, None, a)
        t = t + h
        speeds.append(float(np.linalg.norm(s.v[0])))
    return s, speeds


def test_isa_standard_day_and_a_hot_day() -> None:
    """Sea level, standard day: the ICAO 1.225 kg/m^3 and 1.789e-5 Pa s. A 20 C day at 2100 m:
    the ISA pressure there (78.52 kPa) over R T at 293.15 K, lighter than the standard day's."""
    rho, mu = Atmosphere("isa", 0.0).properties(0.0)
    assert rho[0] == pytest.approx(1.225, rel=1e-6) and mu[0] == pytest.approx(1.7894e-5, rel=1e-3)
    std, _ = Atmosphere("isa", 2100.0).properties(0.0)
    hot, _ = Atmosphere("isa", 2100.0, temperature_c=20.0).properties(0.0)
    assert hot[0] == pytest.approx(78519.9 / (287.05287 * 293.15), rel=1e-4)
    assert hot[0] < std[0]
    below, _ = Atmosphere("isa", 2100.0, temperature_c=20.0).properties(-25.0)  # a 25 m pit floor
    assert below[0] > hot[0] and below[0] / hot[0] - 1.0 < 0.005


def test_mars_glenn_model_at_the_datum_and_high() -> None:
    """NASA Glenn: T = -31 C, p = 0.699 kPa at h = 0: rho = 0.699 / (0.1921 x 242.1) = 0.01503;
    above 7000 m the upper temperature law."""
    rho, mu = Atmosphere("mars_glenn", 0.0).properties(0.0)
    assert rho[0] == pytest.approx(0.699 / (0.1921 * 242.1), rel=1e-9)
    assert 1.0e-5 < mu[0] < 1.4e-5  # CO2 at 242 K
    hi, _ = Atmosphere("mars_glenn", 10000.0).properties(0.0)
    t = -23.4 - 0.00222 * 10000.0 + 273.1
    assert hi[0] == pytest.approx(0.699 * math.exp(-0.9) / (0.1921 * t), rel=1e-9)


def test_sphere_drag_correlation_and_its_crisis() -> None:
    """Morrison's correlation: ~0.4 over the subcritical range the bot flies in (Re 5e4-1.6e5),
    the drag crisis past 2-3e5 (Cd below 0.2 at 5e5)."""
    sub = sphere_cd(np.array([5e4, 1e5, 1.6e5]))
    assert np.all((sub > 0.39) & (sub < 0.46))
    assert sphere_cd(np.array([5e5]))[0] < 0.2
    assert sphere_cd(np.array([1.0]))[0] > 24.0  # Stokes


def test_terminal_velocity_of_a_falling_sphere() -> None:
    """A 10 g, 8 cm sphere dropped in sea-level air reaches v_t = sqrt(2 m g / (rho Cd A)) within
    0.1 %, the density taken where it is after 10 s (a 70 m fall: 0.7 % denser), with a constant Cd
    and with the Re-dependent one (v_t solved as a fixed point)."""
    atm = Atmosphere("isa", 0.0)
    area = math.pi * R_BOT**2
    m, g = 0.01, 9.80665
    for cd_of_re in (_const_cd(0.47), sphere_cd):
        aero = Aero(atm, R_BOT, AeroDraws.nominal(1), cd_of_re=cd_of_re, magnus=False)
        s, _ = _fly(aero, _state([0.0, 0.0, 0.0], m), g, 10.0, 0.01)
        rho, mu = atm.properties(s.p[0, 2])
        vt = 8.0
        for _ in range(50):
            cd = float(cd_of_re(np.array([rho[0] * vt * 2 * R_BOT / mu[0]]))[0])
            vt = math.sqrt(2 * m * g / (rho[0] * cd * area))
        assert float(-s.v[0, 2]) == pytest.approx(vt, rel=1e-3)


def test_drag_only_coast_matches_the_analytic_law() -> None:
    """No gravity, constant Cd: v(t) = v0 / (1 + k v0 t) and x(t) = ln(1 + k v0 t) / k,
    k = rho Cd A / (2 m); a 1 kg bot at 30 m/s for 5 s, RK4 at 50 ms: within 1e-6."""
    atm = Atmosphere("isa", 0.0)
    aero = Aero(atm, R_BOT, AeroDraws.nominal(1), cd_of_re=_const_cd(0.47), magnus=False)
    v0, t = 30.0, 5.0
    s, _ = _fly(aero, _state([v0, 0.0, 0.0]), 0.0, t, 0.05)
    k = 1.225 * 0.47 * math.pi * R_BOT**2 / 2.0
    assert float(s.v[0, 0]) == pytest.approx(v0 / (1 + k * v0 * t), rel=1e-6)
    assert float(s.p[0, 0]) == pytest.approx(math.log(1 + k * v0 * t) / k, rel=1e-6)
    assert float(s.v[0, 0]) < 0.97 * v0  # the drag did something measurable


def test_magnus_lift_is_along_spin_cross_velocity() -> None:
    """Spin +z (counterclockwise seen from above), flying +x: the lift is +y, of magnitude
    0.5 rho C_L(S) A v^2 / m; reversing the spin reverses it; no spin, no lift."""
    atm = Atmosphere("isa", 0.0)
    aero = Aero(atm, R_BOT, AeroDraws.nominal(1), cd_of_re=_const_cd(0.47))
    idx = np.zeros(1, dtype=np.intp)
    v = np.array([[20.0, 0.0, 0.0]])
    args = (idx, np.zeros(1), np.zeros((1, 3)), v)
    up = aero.acceleration(*args, np.array([[0.0, 0.0, 10.0]]), np.ones(1))
    down = aero.acceleration(*args, np.array([[0.0, 0.0, -10.0]]), np.ones(1))
    none = aero.acceleration(*args, np.zeros((1, 3)), np.ones(1))
    s = 10.0 * R_BOT / 20.0
    rho = float(atm.properties(0.0)[0][0])
    lift = 0.5 * rho * float(lift_coefficient(np.array([s]))[0]) * math.pi * R_BOT**2 * 400.0
    assert up[0, 1] == pytest.approx(lift, rel=1e-9) and up[0, 1] > 0.0
    assert down[0, 1] == pytest.approx(-lift, rel=1e-9)
    assert none[0, 1] == 0.0 and up[0, 0] == pytest.approx(none[0, 0])  # the drag is the same


def test_the_air_moves_with_the_wind_and_gusts_have_their_stated_law() -> None:
    """A bot moving with the mean wind feels no drag. Gusts: per-axis sigma as stated (vertical 0.54
    of it), lag-tau correlation e^-1, seeded: the same seed, the same gusts."""
    wind = Wind((3.0, 1.0, 0.0), gust_sigma_mps=0.8, gust_tau_s=2.0)
    atm = Atmosphere("isa", 2100.0, wind=wind)
    aero = Aero(atm, R_BOT, AeroDraws.nominal(1))
    a = aero.acceleration(np.zeros(1, dtype=np.intp), np.zeros(1), np.zeros((1, 3)), np.array([[3.0, 1.0, 0.0]]),
                          np.zeros((1, 3)), np.ones(1))
    assert np.all(a == 0.0)
    d = AeroDraws.draw(0.1, wind, 400, np.random.default_rng(3), 60.0)
    again = AeroDraws.draw(0.1, wind, 400, np.random.default_rng(3), 60.0)
    assert d.gusts is not None and again.gusts is not None and np.array_equal(d.gusts, again.gusts)
    sd = d.gusts.std(axis=(0, 1))
    assert sd[0] == pytest.approx(0.8, rel=0.05) and sd[2] == pytest.approx(0.8 * 0.54, rel=0.05)
    lag = round(2.0 / 0.05)
    x = d.gusts[:, :, 0]
    corr = np.mean(x[:, :-lag] * x[:, lag:]) / np.mean(x * x)
    assert corr == pytest.approx(math.exp(-1.0), abs=0.05)
    assert d.cd_scale.std() == pytest.approx(0.1, rel=0.15)


def _earth(**over: Any) -> dict[str, Any]:
    data = yaml.safe_load((config_dir() / "scenarios" / "earth_field_test.yaml").read_text(encoding="utf-8"))
    data.update(over)
    return {k: v for k, v in data.items() if v is not None}


def _lunar(**over: Any) -> dict[str, Any]:
    data = yaml.safe_load((config_dir() / "scenarios" / "test_pit_40m.yaml").read_text(encoding="utf-8"))
    data.update(over)
    return data


@pytest.mark.parametrize(
    ("data", "field", "words"),
    [
        (_earth(body="venus"), "body", "'venus'"),
        (_earth(atmosphere="thick"), "atmosphere", "'thick'"),
        (_earth(atmosphere="mars_glenn"), "atmosphere", "not an atmosphere of the earth"),
        (_earth(gravity_mps2=1.62), "gravity_mps2", "9.81"),
        (_earth(site_elevation_m=90000.0), "site_elevation_m", "90000.0 m is outside"),
        (_earth(site_elevation_m=-6000.0), "site_elevation_m", "-6000.0 m is outside"),
        (_earth(temperature_c=400.0), "temperature_c", "400.0 C"),
        (_earth(wind={"speed_mps": -2.0}), "wind.speed_mps", ">= 0"),
        (_earth(wind={"gusts": 1.0}), "wind.gusts", "unknown field"),
        (_lunar(atmosphere="isa"), "atmosphere", "not an atmosphere of the moon"),
        (_lunar(site_elevation_m=100.0), "site_elevation_m", "without air"),
        (_lunar(wind={"speed_mps": 3.0}), "wind", "without air"),
    ],
)
def test_the_loader_refuses_bad_air_by_field_and_value(data: dict[str, Any], field: str, words: str) -> None:
    with pytest.raises(scenario.ScenarioError) as exc:
        scenario.from_mapping(data, "bad.yaml")
    assert field in str(exc.value) and words in str(exc.value), str(exc.value)


def test_every_lunar_scenario_flies_without_air() -> None:
    for path in sorted((config_dir() / "scenarios").glob("*.yaml")):
        sc = scenario.load(str(path))
        if sc.body == "moon":
            assert not sc.atmosphere.present and sc.aero() is None, path.name
            assert mc.Draws.draw(sc, 4, np.random.default_rng(1)).aero is None


def test_a_moon_run_is_unchanged_bit_for_bit() -> None:
    """Monte Carlo on test_pit_40m (6 runs, seed 5) as the tree flew it before the world had air
    (numbers recorded on the main branch at that commit): the vacuum path costs and changes nothing.
    Re-recorded once since, when the tube's elevation error began to turn the bot held in it (the
    thrust axis with the tube: touchdown speeds moved by 0.06 m/s at most, landing errors 0.03 m)."""
    r = mc.run("test_pit_40m", runs=6, seed=5, workers=1, with_baseline=False)
    assert r.finite.touchdown_speed_mps.tolist() == [
        1.1856376638364536, 1.440884824855526, 2.571982991602895, 1.883387782359574, 2.027371328558082,
        1.4339132538570876]
    assert r.finite.landing_error_m.tolist() == [
        1.627648228484484, 1.6115032203292587, 5.074655477527118, 0.47418851684081303, 4.24755813299184,
        0.7068448938013391]


def test_earth_air_slows_the_flight_the_moon_does_not(tmp_path: Path) -> None:
    """The same plan flown in the earth_field_test world with and without its air: drag lands it
    differently (it is not a no-op), and every run still touches the floor."""
    sc = scenario.load("earth_field_test")
    r, el = mc.measure(sc, mc.Draws.none(1))
    plans = mc.plan_all(sc, r, el, "finite", math.radians(48.0), 1)
    air = mc.fly_plans(sc, plans, mc.Draws.none(1))
    data = _earth(atmosphere=None, site_elevation_m=None, temperature_c=None, wind=None, body=None)
    data["noise"] = {k: v for k, v in data["noise"].items() if k != "drag_cd_rel"}
    (tmp_path / "vac.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    vac = mc.fly_plans(scenario.load(str(tmp_path / "vac.yaml")), plans, mc.Draws.none(1))
    assert air.result.touched[0] and vac.result.touched[0]
    assert abs(air.result.t_s[0] - vac.result.t_s[0]) > 0.05
