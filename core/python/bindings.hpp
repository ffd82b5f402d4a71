// Registration functions of the nanobind extension vtvl._core, one per area.
#pragma once
#include <nanobind/nanobind.h>

namespace vtvl_py {
void bind_model(nanobind::module_& m);  // vehicle files, mass properties, f, Jacobians, open-loop sim
void bind_qp(nanobind::module_& m);     // the sparse interior-point QP solver
void bind_env(nanobind::module_& m);    // WGS-84, gravity, ISA, MIL-F-8785C wind
void bind_nmpc(nanobind::module_& m);   // the SQP NMPC
void bind_plant(nanobind::module_& m);  // the high-fidelity plant
void bind_sim(nanobind::module_& m);    // the closed loop and Monte Carlo batches
void bind_ekf(nanobind::module_& m);    // the EKF over recorded sensor samples
}  // namespace vtvl_py
