"""MIL-F-8785C Dryden turbulence: Welch PSD of the generated series against
the analytic spectra; WGS-84 J2 gravity against Somigliana normal gravity.

PSD conventions. The spec gives spatial spectra Phi(Omega), Omega in rad/m,
one-sided with int_0^inf Phi dOmega = sigma^2:
    Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
    Phi_w(Omega) = sigma_w^2 (L_w / pi) (1 + 3 (L_w Omega)^2) / (1 + (L_w Omega)^2)^2   (v alike)
Frozen turbulence carried past at V (Taylor): omega = V Omega, so the temporal
one-sided density per rad/s is Phi(omega / V) / V, and per Hz (scipy.signal
.welch's one-sided 'density') S(f) = 2 pi Phi(2 pi f / V) / V; e.g.
    S_u(f) = sigma_u^2 (4 L_u / V) / (1 + (2 pi f L_u / V)^2).
The rotary components (spec, temporal, per rad/s):
    Phi_p(omega) = sigma_w^2 / (V L_w) 0.8 (pi L_w / (4 b))^(1/3) / (1 + (4 b omega / (pi V))^2)
    Phi_q(omega) = (omega / V)^2 / (1 + (4 b omega / (pi V))^2) Phi_w(omega)
    Phi_r(omega) = (omega / V)^2 / (1 + (3 b omega / (pi V))^2) Phi_v(omega)
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate, signal

from vtvl import _core
from vtvl.env import gravity_ecef, wind_params_from_scenario, wind_series

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "jobs" / "paper" / "scenario.json"
FT = 0.3048
HEIGHT_M = 3.0
DT_S = 0.05
DURATION_S = 40000.0
SEED = 20240611


def dryden_scales(dryden: dict, height_m: float) -> dict:
    """MIL-F-8785C low-altitude scales, written out here (h in ft)."""
    h = min(max(height_m / FT, dryden["min_height_ft"]), 1000.0)
    d = 0.177 + 0.000823 * h
    sw = 0.1 * dryden["w20_m_s"]
    su = sw / d**0.4
    lu = h / d**1.2 * FT
    return {"su": su, "sv": su, "sw": sw, "Lu": lu, "Lv": lu, "Lw": h * FT}


def s_first_order(f, sigma, L, V):
    """One-sided PSD per Hz of the u spectrum [(m/s)^2/Hz]."""
    x = 2 * np.pi * np.asarray(f) * L / V
    return sigma**2 * (4 * L / V) / (1 + x**2)


def s_second_order(f, sigma, L, V):
    """One-sided PSD per Hz of the v / w spectrum [(m/s)^2/Hz]."""
    x = 2 * np.pi * np.asarray(f) * L / V
    return sigma**2 * (2 * L / V) * (1 + 3 * x**2) / (1 + x**2) ** 2


@pytest.fixture(scope="module")
def scenario() -> dict:
    return json.loads(SCENARIO.read_text())


@pytest.fixture(scope="module")
def params(scenario) -> dict:
    return wind_params_from_scenario(scenario)


@pytest.fixture(scope="module")
def series(params) -> dict:
    return _core.wind_series(params, HEIGHT_M, DURATION_S, DT_S, SEED)


def band_compare(f, pxx, model, f_lo, f_hi, bands=8):
    """Mean PSD over log-spaced bands of [f_lo, f_hi]: worst |dB| difference."""
    edges = np.geomspace(f_lo, f_hi, bands + 1)
    worst = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        m = (f >= a) & (f < b)
        assert m.sum() >= 2, (a, b)
        db = 10 * np.log10(pxx[m].mean() / model[m].mean())
        worst = max(worst, abs(db))
    return worst


def test_analytic_psd_integrates_to_sigma_squared():
    for sigma, L, V in ((0.98, 23.05, 5.0), (0.5, 3.048, 5.0), (1.3, 100.0, 2.0)):
        var_u, _ = integrate.quad(lambda f: s_first_order(f, sigma, L, V), 0, np.inf, limit=200)
        var_w, _ = integrate.quad(lambda f: s_second_order(f, sigma, L, V), 0, np.inf, limit=200)
        assert var_u == pytest.approx(sigma**2, rel=1e-6)
        assert var_w == pytest.approx(sigma**2, rel=1e-6)


def test_scales_match_core(params):
    mine = dryden_scales(params["dryden"], HEIGHT_M)
    core = _core.dryden_scales(params, HEIGHT_M)
    assert core["sigma_u_m_s"] == pytest.approx(mine["su"], rel=1e-12)
    assert core["sigma_w_m_s"] == pytest.approx(mine["sw"], rel=1e-12)
    assert core["L_u_m"] == pytest.approx(mine["Lu"], rel=1e-12)
    assert core["L_w_m"] == pytest.approx(mine["Lw"], rel=1e-12)


@pytest.mark.parametrize("axis", ["u", "v", "w"])
def test_welch_psd_matches_dryden_within_2_db(params, series, axis):
    dr = params["dryden"]
    V = dr["convection_speed_m_s"]
    sc = dryden_scales(dr, HEIGHT_M)
    sigma, L = sc["s" + axis], sc["L" + axis]
    x = np.asarray(series[f"turb_{axis}_m_s"])
    fb = V / (2 * np.pi * L)  # break frequency V/L [rad/s] in Hz
    # Segments long enough to put ~8 bins below the decade's lower end.
    nperseg = int(round(8.0 / (fb / math.sqrt(10)) / DT_S))
    f, pxx = signal.welch(x, fs=1 / DT_S, nperseg=nperseg, detrend="constant")
    model = (s_first_order if axis == "u" else s_second_order)(f, sigma, L, V)
    worst = band_compare(f, pxx, model, fb / math.sqrt(10), fb * math.sqrt(10))
    assert worst < 2.0, f"{axis}: worst band {worst:.2f} dB (fb = {fb:.4f} Hz)"
    # And the variance itself.
    assert np.std(x) == pytest.approx(sigma, rel=0.05)


def test_rotary_psd_matches_spec_within_2_db(params, series):
    dr = params["dryden"]
    V, b = dr["convection_speed_m_s"], dr["wingspan_m"]
    sc = dryden_scales(dr, HEIGHT_M)
    fs = 1 / DT_S
    nperseg = 2048
    for name, model_fn, fb in (
        (
            "p",
            lambda w: sc["sw"] ** 2 / (V * sc["Lw"]) * 0.8 * (np.pi * sc["Lw"] / (4 * b)) ** (1 / 3)
            / (1 + (4 * b * w / (np.pi * V)) ** 2),
            np.pi * V / (4 * b) / (2 * np.pi),
        ),
        (
            "q",
            lambda w: (w / V) ** 2 / (1 + (4 * b * w / (np.pi * V)) ** 2)
            * s_second_order(w / (2 * np.pi), sc["sw"], sc["Lw"], V) / (2 * np.pi),
            V / sc["Lw"] / (2 * np.pi),
        ),
        (
            "r",
            lambda w: (w / V) ** 2 / (1 + (3 * b * w / (np.pi * V)) ** 2)
            * s_second_order(w / (2 * np.pi), sc["sv"], sc["Lv"], V) / (2 * np.pi),
            V / sc["Lw"] / (2 * np.pi),
        ),
    ):
        x = np.asarray(series[f"turb_{name}_rad_s"])
        f, pxx = signal.welch(x, fs=fs, nperseg=nperseg, detrend="constant")
        model = 2 * np.pi * model_fn(2 * np.pi * f)  # per rad/s -> per Hz
        worst = band_compare(f, pxx, model, fb / math.sqrt(10), fb * math.sqrt(10))
        assert worst < 2.0, f"{name}: worst band {worst:.2f} dB"


def test_wind_series_frame_and_determinism(scenario):
    a = wind_series(SCENARIO, HEIGHT_M, 60.0, 0.01, 7)
    b = wind_series(scenario, HEIGHT_M, 60.0, 0.01, 7)
    c = wind_series(str(SCENARIO), HEIGHT_M, 60.0, 0.01, 8)
    assert list(a.columns) == [
        "time_s", "wind_n_m_s", "wind_e_m_s", "wind_d_m_s", "turb_u_m_s", "turb_v_m_s", "turb_w_m_s",
    ]
    assert len(a) == 6001
    assert a["time_s"].iloc[-1] == pytest.approx(60.0)
    assert a.equals(b)
    assert not np.array_equal(a["turb_u_m_s"].to_numpy(), c["turb_u_m_s"].to_numpy())
    # Wind from 270 deg: mean-wind u is east, v south, w down. Before the gust
    # (t < 20 s) the wind is shear + turbulence only.
    z0 = 0.15 * FT
    shear = 1.0 * math.log(HEIGHT_M / z0) / math.log(6.0 / z0)
    pre = a[a["time_s"] < 20.0]
    np.testing.assert_allclose(pre["wind_e_m_s"], shear + pre["turb_u_m_s"], atol=1e-12)
    np.testing.assert_allclose(pre["wind_n_m_s"], -pre["turb_v_m_s"], atol=1e-12)
    np.testing.assert_allclose(pre["wind_d_m_s"], pre["turb_w_m_s"], atol=1e-12)
    # Long after the gust's onset it is held at its amplitude (N, E, D).
    late = a[a["time_s"] > 50.0]
    np.testing.assert_allclose(late["wind_n_m_s"], 3.6 - late["turb_v_m_s"], atol=1e-12)
    np.testing.assert_allclose(late["wind_e_m_s"], 3.0 + shear + late["turb_u_m_s"], atol=1e-12)
    np.testing.assert_allclose(late["wind_d_m_s"], 3.0 + late["turb_w_m_s"], atol=1e-12)


def normal_gravity(lat_deg: float, h_m: float) -> float:
    """WGS-84 normal gravity: Somigliana (TR8350.2 eq. 4-1) + height (eq. 4-3)."""
    a, f, gm, w = 6378137.0, 1 / 298.257223563, 3.986004418e14, 7.292115e-5
    b = a * (1 - f)
    e2 = f * (2 - f)
    s2 = math.sin(math.radians(lat_deg)) ** 2
    g0 = 9.7803253359 * (1 + 0.00193185265241 * s2) / math.sqrt(1 - e2 * s2)
    m = w * w * a * a * b / gm
    return g0 * (1 - 2 / a * (1 + f + m - 2 * f * s2) * h_m + 3 * h_m**2 / a**2)


@pytest.mark.parametrize(
    "lat, lon, h",
    [(0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (-90.0, 0.0, 0.0), (45.0, 12.0, 0.0), (35.1595, 126.8526, 50.0), (-20.0, -60.0, 2000.0)],
)
def test_gravity_against_somigliana(lat, lon, h):
    g = gravity_ecef(lat, lon, h)
    assert isinstance(g, np.ndarray) and g.shape == (3,)
    assert np.linalg.norm(g) == pytest.approx(normal_gravity(lat, h), rel=1e-4)
    # Along the geodetic down, to the J2 model's arc-seconds.
    phi, lam = math.radians(lat), math.radians(lon)
    down = -np.array([math.cos(phi) * math.cos(lam), math.cos(phi) * math.sin(lam), math.sin(phi)])
    assert np.dot(g / np.linalg.norm(g), down) > math.cos(5e-5)


def test_geodetic_round_trip_and_isa():
    for lat in (35.1595, 89.9, -89.9, 0.0):
        r = _core.geodetic_to_ecef(lat, 126.8526, 50.0)
        lat2, lon2, h2 = _core.ecef_to_geodetic(r)
        assert np.linalg.norm(np.asarray(_core.geodetic_to_ecef(lat2, lon2, h2)) - r) < 1e-3
        assert h2 == pytest.approx(50.0, abs=1e-3)
    s = _core.isa(0.0)
    assert s["density_kg_m3"] == pytest.approx(1.225, rel=1e-6)
    assert s["pressure_Pa"] == pytest.approx(101325.0, rel=1e-9)
    assert _core.isa(11019.1)["density_kg_m3"] == pytest.approx(0.36392, rel=2e-4)
