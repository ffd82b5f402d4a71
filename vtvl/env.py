"""Earth and atmosphere of the high-fidelity plant, from Python.

Thin wrappers over ``vtvl._core``: WGS-84 J2 gravity and the MIL-F-8785C
wind (shear + Dryden turbulence + 1-cosine gust) of a scenario file.
"""
from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from vtvl import _core

__all__ = ["gravity_ecef", "wind_params_from_scenario", "wind_series"]

# The numeric keys of the scenario's ``wind`` object that the core reads; the
# rest ("standard", "low_altitude", "axes", "shape", "*_note") are documentation.
_SHEAR_KEYS = ("reference_speed_m_s", "reference_height_m", "z0_ft", "from_direction_deg")
_DRYDEN_KEYS = ("enabled", "w20_m_s", "reference_height_m", "wingspan_m", "min_height_ft", "convection_speed_m_s")
_GUST_KEYS = ("enabled", "start_s", "length_m", "amplitude_m_s", "convection_speed_m_s")

_COLUMNS = ("time_s", "wind_n_m_s", "wind_e_m_s", "wind_d_m_s", "turb_u_m_s", "turb_v_m_s", "turb_w_m_s")


def gravity_ecef(latitude_deg: float, longitude_deg: float, altitude_m: float) -> np.ndarray:
    """Plumb-line gravity (J2 gravitation + centrifugal) in ECEF [m/s^2].

    At a WGS-84 geodetic point; ``altitude_m`` is the height above the ellipsoid.
    """
    return np.asarray(_core.gravity_ecef(float(latitude_deg), float(longitude_deg), float(altitude_m)))


def _load_scenario(scenario: str | os.PathLike | Mapping[str, Any]) -> Mapping[str, Any]:
    if isinstance(scenario, Mapping):
        return scenario
    with open(scenario, encoding="utf-8") as f:
        return json.load(f)


def _pick(obj: Mapping[str, Any], keys: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(obj, Mapping):
        raise _core.InputError(f"wind.{where}: expected an object")
    out: dict[str, Any] = {}
    for k in keys:
        if k not in obj:
            continue
        v = obj[k]
        if isinstance(v, bool):
            out[k] = v
        elif isinstance(v, (list, tuple, np.ndarray)):
            out[k] = [float(x) for x in v]
        else:
            out[k] = float(v)
    return out


def wind_params_from_scenario(scenario: str | os.PathLike | Mapping[str, Any]) -> dict[str, Any]:
    """The ``wind`` object of a scenario (path or dict) as ``_core``'s wind-params dict.

    Accepts either a whole scenario or its ``wind`` object. Sections that are
    absent are disabled (no shear: zero reference speed).
    """
    sc = _load_scenario(scenario)
    wind = sc.get("wind", sc) if isinstance(sc, Mapping) else sc
    params: dict[str, Any] = {"enabled": bool(wind.get("enabled", True))}
    if "shear" in wind:
        params["shear"] = _pick(wind["shear"], _SHEAR_KEYS, "shear")
    else:
        params["shear"] = {"reference_speed_m_s": 0.0}
    for name, keys in (("dryden", _DRYDEN_KEYS), ("gust", _GUST_KEYS)):
        if name in wind:
            params[name] = _pick(wind[name], keys, name)
        else:
            params[name] = {"enabled": False}
    return params


def wind_series(
    scenario: str | os.PathLike | Mapping[str, Any],
    height_m: float,
    duration_s: float,
    dt_s: float,
    seed: int,
) -> pd.DataFrame:
    """MIL-F-8785C wind of a scenario at a fixed height above ground.

    Samples t = 0, dt, ..., duration (exact sampling of the continuous Dryden
    filters, seeded: the same seed gives the same series). Columns: time_s;
    the total wind (shear + turbulence + gust) in NED, wind_n/e/d_m_s; the
    turbulence in mean-wind axes (u downwind, v to the right, w down),
    turb_u/v/w_m_s.
    """
    params = wind_params_from_scenario(scenario)
    out = _core.wind_series(params, float(height_m), float(duration_s), float(dt_s), int(seed))
    return pd.DataFrame({c: np.asarray(out[c]) for c in _COLUMNS})
