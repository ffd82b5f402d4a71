// RK4 of the prediction model and its sensitivities: with S = d x_s / d(x, u)
// the stage derivatives are dk_i = A_i (S + c_i h dk_{i-1}) + [0 B_i], and
// S_next = S + h/6 (dk_1 + 2 dk_2 + 2 dk_3 + dk_4), the exact Jacobian of the
// discrete RK4 map.
#include "control/nmpc_prediction.hpp"

namespace vtvl::nmpc {

void Prediction::simulate(const State& x, const Input& u, State& x_next) const {
  const double h = sample_time_s / substeps;
  State xs = x, k1, k2, k3, k4, xt;
  for (int s = 0; s < substeps; ++s) {
    model->derivative(xs, u, mp, env, k1);
    xt = xs + 0.5 * h * k1;
    model->derivative(xt, u, mp, env, k2);
    xt = xs + 0.5 * h * k2;
    model->derivative(xt, u, mp, env, k3);
    xt = xs + h * k3;
    model->derivative(xt, u, mp, env, k4);
    xs += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  x_next = xs;
}

void Prediction::simulate_with_sensitivity(const State& x, const Input& u, State& x_next, Sens& S) const {
  const double h = sample_time_s / substeps;
  State xs = x, k1, k2, k3, k4, xt;
  StateMatrix A;
  InputMatrix B;
  Sens dk1, dk2, dk3, dk4, St;
  S.setZero();
  S.leftCols<kNx>().setIdentity();
  for (int s = 0; s < substeps; ++s) {
    model->jacobians(xs, u, mp, env, k1, A, B);
    dk1.noalias() = A * S;
    dk1.rightCols<kNu>() += B;

    xt = xs + 0.5 * h * k1;
    St = S + 0.5 * h * dk1;
    model->jacobians(xt, u, mp, env, k2, A, B);
    dk2.noalias() = A * St;
    dk2.rightCols<kNu>() += B;

    xt = xs + 0.5 * h * k2;
    St = S + 0.5 * h * dk2;
    model->jacobians(xt, u, mp, env, k3, A, B);
    dk3.noalias() = A * St;
    dk3.rightCols<kNu>() += B;

    xt = xs + h * k3;
    St = S + h * dk3;
    model->jacobians(xt, u, mp, env, k4, A, B);
    dk4.noalias() = A * St;
    dk4.rightCols<kNu>() += B;

    xs += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    S += (h / 6.0) * (dk1 + 2.0 * dk2 + 2.0 * dk3 + dk4);
  }
  x_next = xs;
}

}  // namespace vtvl::nmpc
