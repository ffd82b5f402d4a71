"""Section 4.1 identification: kc, ke from a thrust-stand step response; inertia from a bifilar pendulum."""
import math

import numpy as np
import pandas as pd
import pytest

from vtvl.validation import identify
from vtvl.validation.synth import synth_log


@pytest.mark.parametrize("kc,ke", [(12.0, 3.5), (30.0, 6.0)])
def test_throttle_constants_from_the_plants_load_cell_within_5_percent(tmp_path, kc, ke):
    # The log comes from the plant (its command filter, its integrator, load-cell noise); the
    # identification uses its own RK4 of eqs. 4-5.
    data, _ = synth_log("thrust_bench", tmp_path / "tb", {"throttle_dynamics": {"kc": kc, "ke": ke}}, seed=4)
    f = identify.identify_throttle_log(data)
    assert f.kc == pytest.approx(kc, rel=0.05)
    assert f.ke == pytest.approx(ke, rel=0.05)
    assert f.rms_N < 0.3  # the load cell's noise is 0.2 N


def test_throttle_from_a_plain_csv_step_needs_tmax(tmp_path):
    t = np.arange(0, 6, 0.005)
    u = np.where(t < 1, 0.4, np.where(t < 3.5, 0.9, 0.6))
    T = identify.simulate_throttle(t, u, 18.0, 4.2, 26.0, dt=5e-4)
    T += np.random.default_rng(2).normal(0, 0.1, len(t))
    p = tmp_path / "step.csv"
    pd.DataFrame({"time_s": t, "cmd_throttle": u, "meas_thrust_N": T}).to_csv(p, index=False)
    with pytest.raises(ValueError, match="--tmax"):
        identify.identify_throttle_log(p)
    f = identify.identify_throttle_log(p, t_max_N=26.0)
    assert f.kc == pytest.approx(18.0, rel=0.05) and f.ke == pytest.approx(4.2, rel=0.05)


def test_bifilar_formula_against_the_small_angle_equation_of_motion():
    # m g (d/2)^2 / (J L) = omega^2 (torque of two wires carrying m g / 2, each d/2 from the axis)
    m, d, L, J = 4.138, 0.3, 1.5, 0.030765
    f = identify.bifilar_frequency(m, d, L, J)
    omega2 = m * 9.80665 * (d / 2) ** 2 / (J * L)
    assert (2 * math.pi * f) ** 2 == pytest.approx(omega2, rel=1e-12)
    assert identify.bifilar_inertia(m, d, L, f) == pytest.approx(J, rel=1e-12)


@pytest.mark.parametrize("J,signal", [(0.030765, "angle"), (0.52328, "angle"), (0.52328, "energy")])
def test_pendulum_inertia_within_5_percent(tmp_path, J, signal):
    m, d, L = 4.638, 0.35, 1.2
    f = identify.bifilar_frequency(m, d, L, J)
    rng = np.random.default_rng(7)
    t = np.arange(0, 45, 1 / 30) + rng.normal(0, 1e-4, 1350)  # video frames with jitter
    theta = 0.08 * np.exp(-0.03 * t) * np.sin(2 * np.pi * f * t + 0.4)
    y = np.gradient(theta, t) ** 2 if signal == "energy" else theta   # motion energy ~ rate squared
    y = y + rng.normal(0, 0.05 * np.std(y), len(t))
    p = tmp_path / "pendulum.csv"
    pd.DataFrame({"time_s": t, "motion": y}).to_csv(p, index=False)
    r = identify.identify_pendulum(p, m, L, d, signal=signal)
    assert r["inertia_kgm2"] == pytest.approx(J, rel=0.05)
    assert r["frequency_hz"] == pytest.approx(f, rel=0.01)
