"""Dormand-Prince 5(4) of the core against SciPy's DOP853 at rtol 1e-12.

The same right-hand side (the core's 22-state f, exposed to Python) is
integrated by both over 5 s pieces of a hover with a pitch-gimbal doublet,
split at the doublet's edges; each piece starts from the same state, and our
final state must lie within 100 times the tolerance we asked for.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import vtvl
from vtvl.model import hover_initial_state

RTOL, ATOL = 1e-8, 1e-10


@pytest.fixture(scope="module")
def vehicle():
    return vtvl.load_vehicle()


def doublet_pieces():
    """(t0, t1, u) pieces: hover, +2 deg, -2 deg, hover again; none longer than 5 s."""
    trim = vtvl.hover_trim()["throttle_ratio"]
    d = np.deg2rad(2.0)
    segments = [(0.0, 1.0, 0.0), (1.0, 1.5, d), (1.5, 2.0, -d), (2.0, 7.0, 0.0)]
    return [(a, b, np.array([0.0, g, 0.0, trim])) for a, b, g in segments]


def test_pieces_match_dop853(vehicle):
    x = hover_initial_state(vehicle)
    for t0, t1, u in doublet_pieces():
        assert t1 - t0 <= 5.0
        ref = solve_ivp(lambda t, y: vehicle.f_with_fuel(np.ascontiguousarray(y), u), (t0, t1), x,
                        method="DOP853", rtol=1e-12, atol=1e-14)
        assert ref.success
        x_ref = ref.y[:, -1]
        ours = vehicle.simulate(x, [t0], u.reshape(1, 4), t1, "dp54", RTOL, ATOL, 1e-3, 0.0,
                                np.zeros(3), 1.225, False)
        assert ours["status"] == "ok"
        x_end = ours["states"][-1]
        assert ours["time_s"][-1] == pytest.approx(t1, abs=1e-12)
        tol = ATOL + RTOL * np.abs(x_ref)
        ratio = np.abs(x_end - x_ref) / tol
        assert ratio.max() <= 100.0, f"piece [{t0}, {t1}]: worst component {ratio.argmax()} at {ratio.max():.1f} x tol"
        x = x_ref  # next piece starts from the reference state


def test_doublet_actually_moves_the_vehicle(vehicle):
    """The comparison above is not on a trivial trajectory: the doublet tilts the vehicle."""
    import pandas as pd
    pieces = doublet_pieces()
    cmds = pd.DataFrame({"time_s": [p[0] for p in pieces],
                         **{c: [p[2][i] for p in pieces] for i, c in enumerate(vtvl.model.COMMAND_COLUMNS)}})
    df = vtvl.simulate_open_loop(vehicle, cmds, t_end=3.0, rtol=RTOL, atol=ATOL)
    assert np.abs(df["omega_y_rad_s"]).max() > 0.05
    assert np.abs(df["gimbal_y_rad"]).max() > np.deg2rad(1.5)
