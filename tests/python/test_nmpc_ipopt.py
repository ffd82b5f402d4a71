"""The NMPC's OCP written again, independently, in CasADi from the paper's
equations and solved by IPOPT to tight tolerance: the first input move of our
SQP agrees within 1e-4 on several initial states.

Dynamics from the paper (section 2): quaternion kinematics q_dot = 1/2 q o (0, w)
(eq. 15, body->NED), w_dot = J^-1 (M - w x J w) (eq. 16), thrust T R_eff e_x
per engine with R_eff = R_z(dz) R_y(dy) R_inst R_y(dx) (eq. 2, 7-8), throttle
sigma(xi) = (exp(ke xi) - 1) / (exp(ke) - 1) with xi'' = kc (u - sigma) - kc xi'
(eqs. 4-5), gimbal servo d'' = wn^2 (u - d) - 2 zeta wn d' (eq. 10). Only mass
properties, mounts and constants come from vtvl.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

import vtvl  # noqa: E402
from vtvl.files import default_path  # noqa: E402
from vtvl.nmpc import nmpc_solve  # noqa: E402


def _rot_x(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def _rot_y(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rot_z(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _quat_rot(q):
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def _quat_mul(a, b):
    return ca.vertcat(a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                      a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                      a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                      a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0])


class Problem:
    """The OCP of core/include/vtvl/nmpc.hpp in CasADi."""

    def __init__(self, mass_kg: float):
        self.vehicle = vtvl.load_vehicle(default_path("vehicle"), drag=False)
        v = self.vehicle
        ctrl = json.loads(default_path("controller").read_text())["nmpc"]
        self.Ts = ctrl["sample_time_s"]
        self.N = ctrl["prediction_horizon"]
        self.M = ctrl["rk4_substeps"]
        self.blocks = list(ctrl["control_horizon_blocks"])
        w = ctrl["weights"]
        self.Qy = np.array(w["output"]["omega"] + w["output"]["position"] + w["output"]["velocity"], float)
        self.Ru = np.array(w["input"]["gimbal"] + w["input"]["throttle"], float)
        self.Rdu = np.array(w["input_rate"]["gimbal"] + w["input_rate"]["throttle"], float)
        self.w_eps = float(w["slack"])
        soft = ctrl["output_constraints_soft"]
        self.omega_max = np.radians(soft["omega_abs_max_deg_s"])
        self.pd_max = soft["position_down_max_m"]
        self.vh_max = np.array(soft["velocity_horizontal_abs_max_m_s"], float)
        ic = ctrl["input_constraints"]
        self.g_max = np.radians(ic["gimbal_abs_max_deg"])
        self.t_min, self.t_max = ic["throttle_min_fraction_of_max"], ic["throttle_max_fraction_of_max"]
        self.rate_max = np.radians(ctrl["input_rate_constraints"]["gimbal_abs_max_deg_s"])
        self.g = ctrl["prediction_gravity_m_s2"]

        self.mass = mass_kg
        fuel = mass_kg - v.dry_mass_properties()["mass_kg"]
        mp = v.mass_properties(fuel)
        assert abs(mp["mass_kg"] - mass_kg) < 1e-9
        self.fuel = fuel
        self.cg = np.asarray(mp["cg_body_m"])
        self.J = np.asarray(mp["inertia_kgm2"])
        self.mounts = v.engine_mounts()
        self.kc, self.ke = v.throttle_constants()
        self.Tmax = v.thrust_max_each_N
        self.wn = [2 * math.pi * v.servo(i)[0] for i in range(3)]
        self.zeta = [v.servo(i)[1] for i in range(3)]
        self.u_hover = mass_kg * self.g / (self.Tmax * v.engine_count)

        x = ca.SX.sym("x", 21)
        u = ca.SX.sym("u", 4)
        self.f = ca.Function("f", [x, u], [self._rhs(x, u)])
        self.F = ca.Function("F", [x, u], [self._rk4(x, u)])

    def _rhs(self, x, u):
        q, w, vel = x[0:4], x[4:7], x[10:13]
        d, dd, xi, xir = x[13:16], x[16:19], x[19], x[20]
        sigma = (ca.exp(self.ke * xi) - 1) / (math.exp(self.ke) - 1)  # eq. 5
        T = sigma * self.Tmax  # eq. 6
        F = ca.SX.zeros(3)
        Mo = ca.SX.zeros(3)
        for pos, euler in self.mounts:
            r_inst = _rot_z(euler[2]) @ _rot_y(euler[1]) @ _rot_x(euler[0])
            r_eff = _rot_z(d[2]) @ _rot_y(d[1]) @ r_inst @ _rot_y(d[0])  # eq. 2 (paper-notes reading)
            fi = T * r_eff[:, 0]  # eq. 7
            F += fi
            Mo += ca.cross(ca.DM(np.asarray(pos) - self.cg), fi)  # eq. 8
        J = ca.DM(self.J)
        qdot = 0.5 * _quat_mul(q, ca.vertcat(0, w))  # eq. 15
        wdot = ca.solve(J, Mo - ca.cross(w, J @ w))  # eq. 16
        vdot = ca.vertcat(0, 0, self.g) + (_quat_rot(q) @ F) / self.mass  # eq. 14
        ddd = ca.vertcat(*[self.wn[i] ** 2 * (u[i] - d[i]) - 2 * self.zeta[i] * self.wn[i] * dd[i] for i in range(3)])
        xirdot = self.kc * (u[3] - sigma) - self.kc * xir  # eq. 4
        return ca.vertcat(qdot, wdot, vel, vdot, dd, ddd, xir, xirdot)

    def _rk4(self, x, u):
        h = self.Ts / self.M
        for _ in range(self.M):
            k1 = self._rhs(x, u)
            k2 = self._rhs(x + h / 2 * k1, u)
            k3 = self._rhs(x + h / 2 * k2, u)
            k4 = self._rhs(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def block_of(self):
        out, k0 = [], 0
        for b, n in enumerate(self.blocks):
            n = self.N - k0 if b == len(self.blocks) - 1 else n
            out += [b] * n
            k0 += n
        return out

    def nlp(self, x0, ref, u_prev, p=None):
        """(nlp dict, bounds) of the OCP; variables [X (21 (N+1)), U (4 nb), eps].

        x0 (21), ref (N rows of 9) and u_prev (4) are numbers or CasADi symbols
        (then `p` lists the parameters).
        """
        N, nb = self.N, len(self.blocks)
        X = ca.SX.sym("X", 21, N + 1)
        U = ca.SX.sym("U", 4, nb)
        eps = ca.SX.sym("eps")
        bo = self.block_of()
        u_ref = np.array([0, 0, 0, self.u_hover])
        J = 0
        g, lbg, ubg = [X[:, 0] - x0], [0] * 21, [0] * 21
        for k in range(N):
            uk = U[:, bo[k]]
            ukm = u_prev if k == 0 else U[:, bo[k - 1]]
            du = uk - ukm
            J += ca.sumsqr(ca.sqrt(ca.DM(self.Ru)) * (uk - u_ref)) + ca.sumsqr(ca.sqrt(ca.DM(self.Rdu)) * du)
            g.append(self.F(X[:, k], uk) - X[:, k + 1])
            lbg += [0] * 21
            ubg += [0] * 21
            g.append(du[0:3])
            lbg += list(-self.rate_max * self.Ts)
            ubg += list(self.rate_max * self.Ts)
            y = X[4:13, k + 1]
            J += ca.sumsqr(ca.sqrt(ca.DM(self.Qy)) * (y - ref[k]))
            for i in range(3):
                g += [y[i] - eps, y[i] + eps]
                lbg += [-ca.inf, -self.omega_max[i]]
                ubg += [self.omega_max[i], ca.inf]
            g.append(y[5] - eps)
            lbg.append(-ca.inf)
            ubg.append(self.pd_max)
            for i in range(2):
                g += [y[6 + i] - eps, y[6 + i] + eps]
                lbg += [-ca.inf, -self.vh_max[i]]
                ubg += [self.vh_max[i], ca.inf]
        J += self.w_eps * eps ** 2
        z = ca.vertcat(ca.vec(X), ca.vec(U), eps)
        lbx = [-ca.inf] * (21 * (N + 1))
        ubx = [ca.inf] * (21 * (N + 1))
        for _ in range(nb):
            lbx += list(-self.g_max) + [self.t_min]
            ubx += list(self.g_max) + [self.t_max]
        lbx.append(0.0)
        ubx.append(ca.inf)
        nlp = {"x": z, "f": J, "g": ca.vertcat(*g)}
        if p is not None:
            nlp["p"] = p
        return nlp, dict(lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)

    def initial_guess(self, x0):
        """Hover trim held, states simulated from x0 (our SQP's cold start)."""
        u_ref = np.array([0, 0, 0, min(max(self.u_hover, self.t_min), self.t_max)])
        xs = [np.asarray(x0, float)]
        for _ in range(self.N):
            xs.append(np.asarray(self.F(xs[-1], u_ref)).ravel())
        return np.concatenate([np.concatenate(xs), np.tile(u_ref, len(self.blocks)), [0.0]])

    def solve_ipopt(self, x0, ref, u_prev):
        nlp, args = self.nlp(x0, [ref[k] for k in range(self.N)], ca.DM(u_prev))
        args["x0"] = self.initial_guess(x0)
        opts = {"ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-12, "ipopt.print_level": 0, "print_time": False,
                "ipopt.max_iter": 500}
        solver = ca.nlpsol("ocp", "ipopt", nlp, opts)
        sol = solver(**args)
        assert solver.stats()["success"], solver.stats()["return_status"]
        z = np.asarray(sol["x"]).ravel()
        nU = 21 * (self.N + 1)
        return z[nU:nU + 4], float(sol["f"])


def _random_states(vehicle, mass, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x = np.array(vehicle.hover_state(mass))
        rv = np.radians(3) * rng.uniform(-1, 1, 3)
        a = np.linalg.norm(rv)
        dq = np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * rv / a])
        q = x[0:4]
        x[0:4] = [q[0] * dq[0] - q[1] * dq[1] - q[2] * dq[2] - q[3] * dq[3],
                  q[0] * dq[1] + q[1] * dq[0] + q[2] * dq[3] - q[3] * dq[2],
                  q[0] * dq[2] - q[1] * dq[3] + q[2] * dq[0] + q[3] * dq[1],
                  q[0] * dq[3] + q[1] * dq[2] - q[2] * dq[1] + q[3] * dq[0]]
        x[4:7] = np.radians(1) * rng.uniform(-1, 1, 3)
        x[7:10] = 0.3 * rng.uniform(-1, 1, 3)
        x[10:13] = 0.2 * rng.uniform(-1, 1, 3)
        x[13:16] = np.radians(0.5) * rng.uniform(-1, 1, 3)
        x[19] += 0.01 * rng.uniform(-1, 1)
        out.append(x)
    return out


@pytest.fixture(scope="module")
def problem():
    v = vtvl.load_vehicle(default_path("vehicle"))
    mass = v.mass_properties(v.fuel_initial_kg)["mass_kg"]
    return Problem(mass)


def test_casadi_dynamics_match_the_core_model(problem):
    """The independent CasADi right-hand side equals the core's (drag off) at random points."""
    rng = np.random.default_rng(1)
    for x in _random_states(problem.vehicle, problem.mass, 3, 5):
        x[16:19] = rng.uniform(-0.5, 0.5, 3)
        x[20] = rng.uniform(-0.3, 0.3)
        u = np.array([0.03, -0.1, 0.08, 0.8])
        ours = np.asarray(problem.vehicle.f(x, u, problem.fuel))
        theirs = np.asarray(problem.f(x, u)).ravel()
        np.testing.assert_allclose(ours, theirs, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("case", range(4))
def test_first_move_matches_ipopt(problem, case):
    states = _random_states(problem.vehicle, problem.mass, 4, 2024)
    targets = [np.array([0.0, -1.0, -3.0]), np.array([0.3, 0.2, -0.5]), np.array([-0.5, 0.5, 0.2]),
               np.array([0.0, 0.0, 0.0])]
    x0 = states[case]
    ref = np.zeros((problem.N, 9))
    ref[:, 3:6] = targets[case]
    if case == 0:  # a climbing ramp with its velocity reference
        ref[:, 3:6] = np.outer(np.arange(1, problem.N + 1) * problem.Ts, [0, -1, -3])
        ref[:, 6:9] = [0, -1, -3]
    u_prev = np.array([0.0, 0.0, 0.0, problem.u_hover])
    u_ip, cost_ip = problem.solve_ipopt(x0, ref, u_prev)
    u_ours, rep = nmpc_solve(default_path("vehicle"), default_path("controller"), x0, ref, u_prev, problem.mass,
                             max_sqp_iterations=100, max_solve_time_s=0.0)
    assert rep["status"] == "solved", rep["status"]
    assert rep["kkt_residual"] <= 1e-6
    np.testing.assert_allclose(u_ours, u_ip, atol=1e-4, rtol=0)
    assert abs(rep["cost"] - cost_ip) <= 1e-6 * (1 + abs(cost_ip))
