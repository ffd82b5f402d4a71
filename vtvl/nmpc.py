"""The NMPC of paper section 3 (Table 1) from Python.

`Nmpc(vehicle, controller, scenario)` wraps the C++ SQP controller
(`vtvl._core.Nmpc`); `nmpc_solve(...)` solves one OCP with explicit output
references. The optimal control problem, its parametrisation and the solver
are documented in core/include/vtvl/nmpc.hpp. Units SI, angles in radians.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from vtvl import _core
from vtvl.files import PathOrDict, read_json_source

#: Settings that may be overridden on top of the controller file.
OVERRIDES = ("method", "qp_formulation", "max_sqp_iterations", "tolerance", "max_solve_time_s", "rk4_substeps",
             "warm_start", "velocity_reference", "qp_eps_abs", "qp_warm_start_shift")


class Nmpc:
    """The SQP NMPC over a vehicle, a controller and (optionally) a scenario file (paths or dicts).

    Keyword overrides (see OVERRIDES): method="sqp"|"rti", qp_formulation="condensed"|"sparse",
    max_sqp_iterations, tolerance, max_solve_time_s, rk4_substeps, warm_start,
    velocity_reference="reference"|"zero", qp_eps_abs, qp_warm_start_shift (0 = fresh QP starts).
    """

    def __init__(self, vehicle: PathOrDict, controller: PathOrDict, scenario: PathOrDict | None = None,
                 **overrides: Any):
        unknown = sorted(set(overrides) - set(OVERRIDES))
        if unknown:
            raise ValueError(f"unknown NMPC setting(s): {', '.join(unknown)}")
        vt, vl, _ = read_json_source(vehicle, "vehicle")
        ct, cl, _ = read_json_source(controller, "controller")
        st, sl = "", "<scenario>"
        if scenario is not None:
            st, sl, _ = read_json_source(scenario, "scenario")
        self._core = _core.Nmpc(vt, vl, ct, cl, st, sl, dict(overrides))
        self.has_reference = scenario is not None

    @property
    def horizon(self) -> int:
        """Prediction horizon N [samples]."""
        return self._core.horizon

    @property
    def sample_time_s(self) -> float:
        """Sample time Ts [s]."""
        return self._core.sample_time_s

    @property
    def default_mass_kg(self) -> float:
        """Vehicle mass at its initial fuel [kg]."""
        return self._core.default_mass_kg

    def solve(self, x0, t: float, u_prev, mass_kg: float | None = None) -> tuple[np.ndarray, dict]:
        """One control step at time t with the scenario's reference preview.

        Returns (command (4,), report); the report holds status, sqp_iterations,
        qp_iterations, kkt_residual, cost, slack, solve_time_s and the plan.
        """
        if not self.has_reference:
            raise ValueError("Nmpc.solve needs a scenario; use solve_with_reference")
        mass = self.default_mass_kg if mass_kg is None else float(mass_kg)
        u, rep = self._core.step(float(t), np.asarray(x0, float), np.asarray(u_prev, float), mass)
        return np.asarray(u), rep

    def solve_with_reference(self, x0, reference, u_prev, mass_kg: float | None = None) -> tuple[np.ndarray, dict]:
        """One step with explicit output references r_1..r_N, an (N, 9) array of [omega, p, v]."""
        mass = self.default_mass_kg if mass_kg is None else float(mass_kg)
        ref = np.ascontiguousarray(np.asarray(reference, float))
        u, rep = self._core.step_with_reference(np.asarray(x0, float), np.asarray(u_prev, float), mass, ref)
        return np.asarray(u), rep

    def prepare(self, t: float, mass_kg: float | None = None) -> None:
        """RTI preparation (shift + linearisation) for the step at t."""
        self._core.prepare(float(t), self.default_mass_kg if mass_kg is None else float(mass_kg))

    def reset(self) -> None:
        """Forget the warm start."""
        self._core.reset()


def nmpc_solve(vehicle: PathOrDict, controller: PathOrDict, x0, reference, u_prev, mass_kg: float | None = None,
               **overrides: Any) -> tuple[np.ndarray, dict]:
    """Solve one NMPC problem from a cold start: (command (4,), report).

    `reference` is an (N, 9) array of output references [omega, p, v] for
    steps 1..N; the mass defaults to the vehicle's at its initial fuel.
    """
    n = Nmpc(vehicle, controller, None, **overrides)
    return n.solve_with_reference(x0, reference, u_prev, mass_kg)
