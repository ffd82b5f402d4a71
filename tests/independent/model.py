"""The comparison model of ../shared/docs/measured-data.md, written apart from the project's code.

Independent of vtvl/ and core/: built from the contract text (measured-data.md: the comparison model and the
effect library), the paper (eqs. 2-10, 16; Table 2) and DESIGN.md's conventions (active right-handed rotations,
R_inst = R_z(yaw) R_y(pitch) R_x(roll), R_eff = R_z(dz) R_y(dy) R_inst R_y(dx), quaternions scalar first, body to
NED, body FRD with +x the thrust axis). The vehicle file is read as plain JSON. Used by gen.py (the independent
log generator) and test_reference.py (the term-by-term check of the project's plant bindings).

Choices the contract leaves open (stated so a disagreement can be judged): gravity is WGS-84 J2 plus centrifugal at
the site, in the site's NED, with the Coriolis term and the Earth rate (the NED frame turns with the Earth, no
transport rate); the gyro measures the inertial body rate; the CG offset moves the CG only (the inertia about the
CG stays the model's); ground effect uses the height of the body origin (the engines' plane) above the ground; the
misalignment tilts the thrust axis by R_z(a_z) R_y(a_y) in front of R_eff; ISA density at the site altitude plus
the height.
"""
import json
import math
from pathlib import Path

import numpy as np

E_X, E_Y, E_Z = np.eye(3)

# WGS-84
MU = 3.986004418e14
A_EARTH = 6378137.0
F_EARTH = 1.0 / 298.257223563
J2 = 1.08262982131e-3
OMEGA_EARTH = 7.292115e-5


def cross(a, b):
    """a x b of two 3-vectors (numpy's cross costs ~50x more on these small arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def quat_to_dcm(q):
    """Body-to-NED rotation of a scalar-first unit quaternion."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quat_mul(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw])


def quat_from_rotvec(r):
    a = float(np.linalg.norm(r))
    if a < 1e-15:
        return np.array([1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]])
    s = math.sin(a / 2) / a
    return np.array([math.cos(a / 2), s * r[0], s * r[1], s * r[2]])


def isa_density(alt_m):
    """ISA troposphere density at a geometric altitude (the geopotential difference is far below 1e-5 here)."""
    t = 288.15 - 0.0065 * alt_m
    p = 101325.0 * (t / 288.15) ** (9.80665 / (0.0065 * 287.05287))
    return p / (287.05287 * t)


def site_frame(lat_deg, lon_deg, alt_m):
    """ECEF position of the site, the ECEF-to-NED matrix, J2+centrifugal gravity and the Earth rate in NED."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    e2 = F_EARTH * (2 - F_EARTH)
    n = A_EARTH / math.sqrt(1 - e2 * math.sin(lat) ** 2)
    r = np.array([(n + alt_m) * math.cos(lat) * math.cos(lon), (n + alt_m) * math.cos(lat) * math.sin(lon),
                  (n * (1 - e2) + alt_m) * math.sin(lat)])
    c_ne = np.array([[-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
                     [-math.sin(lon), math.cos(lon), 0.0],
                     [-math.cos(lat) * math.cos(lon), -math.cos(lat) * math.sin(lon), -math.sin(lat)]])
    rn = float(np.linalg.norm(r))
    zr2 = (r[2] / rn) ** 2
    k = 1.5 * J2 * (A_EARTH / rn) ** 2
    g = -MU / rn ** 3 * np.array([r[0] * (1 + k * (1 - 5 * zr2)), r[1] * (1 + k * (1 - 5 * zr2)),
                                  r[2] * (1 + k * (3 - 5 * zr2))])
    om = np.array([0.0, 0.0, OMEGA_EARTH])
    g = g - cross(om, cross(om, r))
    return {"r_ecef": r, "c_ne": c_ne, "gravity_ned": c_ne @ g, "omega_earth_ned": c_ne @ om}


def servo_gains(vehicle):
    """(natural frequency rad/s, damping) per gimbal axis x, y, z from the vehicle file (eq. 10 as Kp/J, Kd/J)."""
    s = vehicle["gimbal"]["servo"]
    return [(2 * math.pi * s[a]["natural_freq_hz"], s[a]["damping_ratio"]) for a in ("trim_x", "pitch_y", "yaw_z")]


class Vehicle:
    """The vehicle file's quantities, read as data."""

    def __init__(self, path_or_dict):
        v = path_or_dict if isinstance(path_or_dict, dict) else json.loads(Path(path_or_dict).read_text())
        self.raw = v
        eng = v["engines"]
        self.n_eng = int(eng["count"])
        self.t_max_each = float(eng["thrust_max_each_N"])
        self.m_eng = float(eng["mass_each_kg"])
        self.j_e = float(eng["inertia_own_yy_kgm2"])
        self.kc, self.ke = float(eng["throttle"]["kc"]), float(eng["throttle"]["ke"])
        self.idle_flow = float(eng["fuel_flow"]["idle_kg_s"])
        self.flow_per_n = float(eng["fuel_flow"]["per_thrust_kg_per_N_s"])
        mounts = eng.get("mounts")
        if mounts and len(mounts) == self.n_eng:
            pos = [np.array(m["position_body_m"], float) for m in mounts]
            eul = [m["install_euler_rad"] for m in mounts]
        else:
            lay = eng["layout"]
            pos, eul = [], []
            for k in range(self.n_eng):
                a = math.radians(lay["first_angle_deg"] + k * 360.0 / self.n_eng)
                pos.append(np.array([lay["axial_position_body_m"], lay["radius_m"] * math.cos(a),
                                     lay["radius_m"] * math.sin(a)]))
                eul.append([a, 0.0, 0.0])
        self.eng_pos = pos
        self.r_inst = [rz(e[2]) @ ry(e[1]) @ rx(e[0]) for e in eul]
        g = v["gimbal"]
        self.j_f = float(g["inertia_frame_yy_kgm2"])
        self.servo = servo_gains(v)
        self.backlash_hw = np.radians(g["backlash_half_width_deg"])
        self.cmd_limits = np.radians(g["command_limits_deg"])
        self.tau_cmd = 1.0 / (2 * math.pi * v["command_filter"]["cutoff_hz"])
        self.cda = np.array(v["aero"]["cda_body_m2"], float)
        self.cp = np.array(v["aero"]["center_of_pressure_body_m"], float)
        st = v["mass"]["structure"]
        self.m_struct = float(st["mass_kg"])
        self.cg_struct = np.array(st["cg_body_m"], float)
        self.i_struct = np.array(st["inertia_about_own_cg_kgm2"], float)
        self.tanks = [(np.array(t["position_body_m"], float), float(t["fraction"])) for t in v["fuel"]["tanks"]]
        self.fuel0 = float(v["fuel"]["initial_kg"])
        self.sensors = v["sensors"]
        self.feet = np.array(v["landing_gear"]["feet_body_m"], float)
        site = v["site"]
        self.site_alt = float(site["altitude_m"])
        self.site = site_frame(site["latitude_deg"], site["longitude_deg"], site["altitude_m"])

    def mass_properties(self, fuel_kg):
        """Mass, CG and inertia about the CG: the structure (parallel axis), each engine and tank as a point mass."""
        if not hasattr(self, "_dry"):
            parts = [(self.m_struct, self.cg_struct, self.i_struct)]
            parts += [(self.m_eng, p, np.zeros((3, 3))) for p in self.eng_pos]
            m = sum(p[0] for p in parts)
            s1 = sum(p[0] * p[1] for p in parts)
            j0 = sum(ii + mi * (ri @ ri * np.eye(3) - np.outer(ri, ri)) for mi, ri, ii in parts)  # about the origin
            self._dry = (m, s1, j0)
        m, s1, j0 = self._dry
        for p, f in self.tanks:
            mf = fuel_kg * f
            m, s1, j0 = m + mf, s1 + mf * p, j0 + mf * (p @ p * np.eye(3) - np.outer(p, p))
        cg = s1 / m
        return m, cg, j0 - m * (cg @ cg * np.eye(3) - np.outer(cg, cg))


def effective_throttle(ke, xi):
    """Eq. 5, held within [0, 1]."""
    return min(max((math.exp(ke * xi) - 1.0) / (math.exp(ke) - 1.0), 0.0), 1.0)


def throttle_state_for(ke, sigma):
    return math.log(1.0 + sigma * (math.exp(ke) - 1.0)) / ke


def thrust_directions(veh, d, misalignment=(0.0, 0.0)):
    """Each engine's thrust axis in body axes, eq. 2: R_mis R_z(dz) R_y(dy) R_inst,k R_y(dx) e_x."""
    g = rz(d[2]) @ ry(d[1])
    mis = rz(misalignment[1]) @ ry(misalignment[0])
    tr = ry(d[0])[:, 0]
    return [mis @ g @ r @ tr for r in veh.r_inst]


def thrust_each(veh, sigma, effects, height_m=None, t=0.0, extra=None):
    """Eq. 6 per engine with the thrust-side effects (thrust_scale, ground_effect; and generator-only extras)."""
    t_each = sigma * veh.t_max_each
    if "thrust_scale" in effects:
        t_each *= effects["thrust_scale"]["scale"]
    if "ground_effect" in effects and height_m is not None:
        ge = effects["ground_effect"]
        t_each *= 1.0 + ge["gain"] * math.exp(-max(height_m, 0.0) / ge["height_scale_m"])
    if extra and "thrust_ripple" in extra:
        r = extra["thrust_ripple"]
        t_each *= 1.0 + r["amplitude"] * math.sin(2 * math.pi * r["freq_hz"] * t)
    return t_each


def thrust_force_moment(veh, t_each, d, cg, misalignment=(0.0, 0.0)):
    """Eqs. 7-8: body force and moment about the CG of the engines, each at its mount."""
    f = np.zeros(3)
    m = np.zeros(3)
    for p, u in zip(veh.eng_pos, thrust_directions(veh, d, misalignment)):
        fk = t_each * u
        f += fk
        m += cross(p - cg, fk)
    return f, m


def drag_force_moment(cda, cp, cg, rho, v_air_body):
    """F_i = -1/2 rho CdA_i |v_a| v_a,i in body axes, at the centre of pressure."""
    f = -0.5 * rho * cda * np.linalg.norm(v_air_body) * v_air_body
    return f, cross(cp - cg, f)


def reaction_axes(veh, d):
    """a_x,k (per engine), a_y, a_z of servo_reaction_torque."""
    a_z = E_Z.copy()
    a_y = rz(d[2]) @ E_Y
    g = rz(d[2]) @ ry(d[1])
    return [g @ r @ E_Y for r in veh.r_inst], a_y, a_z


def reaction_momentum(veh, scale, d, d_dot):
    a_x, a_y, a_z = reaction_axes(veh, d)
    return scale * (sum(veh.j_e * d_dot[0] * a for a in a_x) + veh.j_f * d_dot[1] * a_y + veh.j_f * d_dot[2] * a_z)


def reaction_torque(veh, scale, d, d_dot, d_ddot, omega):
    """-(d h_g/dt)_body - w x h_g with the turning axes: d a_y/dt = dz' e_z x a_y,
    d a_x,k/dt = dz' e_z x a_x,k + dy' a_y x a_x,k."""
    a_x, a_y, a_z = reaction_axes(veh, d)
    da_y = d_dot[2] * cross(a_z, a_y)
    dh = veh.j_f * (d_ddot[1] * a_y + d_dot[1] * da_y) + veh.j_f * d_ddot[2] * a_z
    for a in a_x:
        da = d_dot[2] * cross(a_z, a) + d_dot[1] * cross(a_y, a)
        dh = dh + veh.j_e * (d_ddot[0] * a + d_dot[0] * da)
    dh = scale * dh
    h = reaction_momentum(veh, scale, d, d_dot)
    return -dh - cross(omega, h)


def rigid_body_rates(j, moment, omega):
    """J w_dot = M - w x (J w) (eq. 16 with the gyroscopic term)."""
    return np.linalg.solve(j, moment - cross(omega, j @ omega))


def translational_rates(m, r_bn, force_body, v_ned, site):
    """dv/dt in the site's NED: gravity (J2 + centrifugal) + R F / m - 2 Omega x v."""
    return site["gravity_ned"] + r_bn @ force_body / m - 2.0 * cross(site["omega_earth_ned"], v_ned)


def quaternion_rates(q, omega_inertial_body, r_bn, site):
    """dq/dt = 1/2 q o (w - R^T Omega_earth): the body rate relative to the turning NED frame."""
    w_rel = omega_inertial_body - r_bn.T @ site["omega_earth_ned"]
    return 0.5 * quat_mul(q, np.array([0.0, *w_rel]))
