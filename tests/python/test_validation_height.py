"""The height a flight comparison evaluates the ground effect at (vtvl.validation.height),
checked against trajectories and ground geometry made here from their definitions: the
smoothed down position against a known motion under noisy fixes and accelerometer, and the
landing surface against altimeter slant ranges computed by intersecting the beam with the ground."""
import numpy as np

from vtvl.validation.compare import quat_to_rot
from vtvl.validation.height import STANDARD_GRAVITY_M_S2, landing_surface_height, smooth_down_position


def test_the_down_position_is_recovered_to_millimetres_from_centimetre_fixes():
    rng = np.random.default_rng(4)
    t = np.round(np.arange(0.0, 12.0, 0.005), 9)
    w = 2 * np.pi * 0.3
    p = -0.3 - 0.2 * np.sin(w * t) - 0.05 * t          # down position [m]
    v = -0.2 * w * np.cos(w * t) - 0.05
    a = 0.2 * w * w * np.sin(w * t)
    sig_a = np.full(len(t), 0.03)
    a_meas = a - STANDARD_GRAVITY_M_S2 + 0.002 + sig_a * rng.standard_normal(len(t))  # (R f)_d, a small g error
    idx = np.arange(0, len(t), 20)                      # 10 Hz fixes
    p_fix = p[idx] + 0.02 * rng.standard_normal(len(idx))
    v_fix = v[idx] + 0.05 * rng.standard_normal(len(idx))
    est = smooth_down_position(t, a_meas, idx, p_fix, v_fix, 0.02, 0.05, sig_a)
    inner = (t > 0.5) & (t < 11.5)
    err = np.sqrt(np.mean((est - p)[inner] ** 2))
    assert err < 0.004, err                             # the fixes alone: 0.02
    assert np.sqrt(np.mean((np.interp(t, t[idx], p_fix) - p) ** 2)) > 3 * err


def _vehicle():
    return {"sensors": {"altimeter": {"position_body_m": [0.15, 0.0, 0.0]}},
            "landing_gear": {"feet_body_m": [[0.0, 0.2, 0.2], [0.0, -0.2, 0.2], [0.0, -0.2, -0.2], [0.0, 0.2, -0.2]]}}


def test_the_landing_surface_is_found_from_the_altimeter():
    import pandas as pd
    veh = _vehicle()
    feet = np.array(veh["landing_gear"]["feet_body_m"])
    alt = np.array(veh["sensors"]["altimeter"]["position_body_m"])
    cg = np.array([0.4, 0.0, 0.0])
    rng = np.random.default_rng(7)
    t = np.round(np.arange(0.0, 8.0, 0.005), 9)
    for tilt_deg, h_ls in ((0.0, -0.035), (10.0, 0.04)):
        a = np.radians(tilt_deg)  # body x up, then tilted about north
        base = np.array([np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0])
        tq = np.array([np.cos(a / 2), np.sin(a / 2), 0.0, 0.0])
        w1, x1, y1, z1 = tq; w2, x2, y2, z2 = base
        q = np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                      w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
        R = np.repeat(quat_to_rot(q[None, :]), len(t), 0)
        pos_d = -0.5 - 0.3 * np.sin(0.5 * t)            # CG down position; take-off ground at down = 0
        feet_d = pos_d[:, None] + np.einsum("ij,kj->ki", R[0], feet - cg)[None, :, 2]
        feet_height = -feet_d.max(axis=1)
        p_alt_d = pos_d + (R[0] @ (alt - cg))[2]
        beam_d = -R[0][2, 0]
        slant = (-h_ls - p_alt_d) / beam_d              # to the plane at height h_ls above the pad
        reading = slant - (alt[0] - feet[:, 0].mean()) + 0.02 * rng.standard_normal(len(t))
        d = pd.DataFrame({"time_s": t, "height_agl_m": np.where(np.arange(len(t)) % 4 == 0, reading, np.nan)})
        out = landing_surface_height(d, veh, t, R, feet_height, np.ones(len(t), bool))
        assert abs(out["height_m"] - h_ls) < 0.004, (tilt_deg, out)
    assert landing_surface_height(d.drop(columns="height_agl_m"), veh, t, R, feet_height, np.ones(len(t), bool)) is None
