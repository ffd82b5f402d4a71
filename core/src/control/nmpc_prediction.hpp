// The NMPC prediction over one sample: RK4 of the prediction model and the
// exact derivatives of the RK4 map (internal differentiation through the
// stages). Allocation-free.
//
// The stage Jacobians of the drag-free prediction model are written out by
// hand in their block structure (StageJacobian; checked against the AD
// Jacobians of VehicleModel::jacobians in the tests) and the RK4 chain
// multiplies only the nonzero blocks. A model with drag falls back to the AD
// Jacobians and dense products.
#pragma once
#include "vtvl/model.hpp"

namespace vtvl::nmpc {

using Sens = Eigen::Matrix<double, kNx, kNx + kNu>;  // [dF/dx dF/du]
using PlayB = Eigen::Matrix<double, kNx, 3>;         // dF/du of the gimbal inputs

// Nonzero blocks of [df/dx df/du] of the drag-free model (eq. 17):
//   dq/dt  <- q, omega          d omega/dt <- omega, gimbal, throttle
//   dp/dt  <- v (identity)      dv/dt      <- q, gimbal, throttle
//   gimbal servo and throttle: linear except sigma(xi), inputs enter there only.
struct StageJacobian {
  Eigen::Matrix<double, 4, 4> qq;  // d qdot / d q
  Eigen::Matrix<double, 4, 3> qw;  // d qdot / d omega
  Mat3 ww;                         // d omegadot / d omega
  Mat3 wg;                         // d omegadot / d gimbal
  Vec3 wt;                         // d omegadot / d throttle state
  Eigen::Matrix<double, 3, 4> vq;  // d vdot / d q
  Mat3 vg;                         // d vdot / d gimbal
  Vec3 vt;                         // d vdot / d throttle state
  double tt = 0;                   // d throttle_rate_dot / d throttle state
};

// The prediction model at fixed mass properties, integrated over one sample.
struct Prediction {
  const VehicleModel* model = nullptr;  // prediction model (no drag)
  MassProperties mp;                    // held over the horizon
  Environment env;                      // calm air (unused without drag)
  double sample_time_s = 0.1;           // Ts [s]
  int substeps = 4;                     // RK4 substeps per sample

  // x_next = F(x, u).
  void simulate(const State& x, const Input& u, State& x_next) const;
  // x_next = F(x, u) and S = [dF/dx dF/du].
  void simulate_with_sensitivity(const State& x, const Input& u, State& x_next, Sens& S) const;
  // dx = f(x, u) and the dense Jacobians from the hand-written blocks
  // (drag-free model only; the test oracle compares them with the AD ones).
  void analytic_jacobians(const State& x, const Input& u, State& dx, StateMatrix& A, InputMatrix& B) const;
  // dx = f(x, u) and the blocks of its Jacobian (drag-free model only); J_inv = inverse inertia.
  void stage_jacobian(const State& x, const Input& u, const Mat3& J_inv, State& dx, StageJacobian& J) const;

 private:
  void simulate_with_sensitivity_ad(const State& x, const Input& u, State& x_next, Sens& S) const;
};

}  // namespace vtvl::nmpc
