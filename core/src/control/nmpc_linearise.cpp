// The NMPC's QP data at an iterate: shooting defects and sensitivities,
// the cost gradient, the bounds of every row in delta form, the OCP cost and
// the NLP KKT residual. Allocation-free.
#include <algorithm>
#include <cmath>

#include "control/nmpc_play.hpp"
#include "control/nmpc_workspace.hpp"

namespace vtvl {

using nmpc::kInf;
using nmpc::kRateRows;
using nmpc::kSoftRows;

void Nmpc::Impl::set_mass(double m) {
  mass_kg = m;
  pred.mp = model->mass_properties(model->fuel_for_mass(m));
  uref << 0, 0, 0, model->hover_trim(m).throttle_ratio;
}

void Nmpc::Impl::set_reference(double t_s) {
  const double Ts = s.sample_time_s;
  for (int k = 1; k <= lay.N; ++k) {
    const double tk = t_s + k * Ts;
    R.col(k - 1).head<3>().setZero();
    R.col(k - 1).segment<3>(3) = reference.position(tk);
    if (s.velocity_reference == NmpcVelocityReference::reference)
      R.col(k - 1).segment<3>(6) = reference.velocity(tk);
    else
      R.col(k - 1).segment<3>(6).setZero();
  }
}

void Nmpc::Impl::effective_inputs(const MatX& Uc, MatX& Vc, bool derivatives) {
  Vc = Uc;
  if (!play_on) return;
  const int nb = lay.nb;
  for (int i = 0; i < 3; ++i) {
    double p = p0(i);
    for (int b = 0; b < nb; ++b) {
      double dp = 0, du = 1;
      const double v = nmpc::smooth_play(p, Uc(iu::gimbal + i, b), play_hw(i), play_eps(i), dp, du);
      Vc(iu::gimbal + i, b) = v;
      if (derivatives) {
        Vd(i, b * nb + b) = du;
        for (int j = 0; j < b; ++j) Vd(i, b * nb + j) = dp * Vd(i, (b - 1) * nb + j);
      }
      p = v;
    }
  }
}

void Nmpc::Impl::shift_plan() {
  if (!plan_valid) return;
  const int N = lay.N;
  for (int k = 0; k < N; ++k) Xplan.col(k) = Xplan.col(k + 1);
  for (int k = 0; k + 1 < N; ++k) Uplan.col(k) = Uplan.col(k + 1);
  // Multipliers stage by stage; the new x_0 inherits the costate of the old x_1.
  yplan.segment<kNx>(lay.row_init) = -yplan.segment<kNx>(lay.row_dyn);
  for (int k = 0; k + 1 < N; ++k) {
    yplan.segment<kNx>(lay.row_dyn + k * kNx) = yplan.segment<kNx>(lay.row_dyn + (k + 1) * kNx);
    yplan.segment<kSoftRows>(lay.row_soft + k * kSoftRows) =
        yplan.segment<kSoftRows>(lay.row_soft + (k + 1) * kSoftRows);
  }
}

void Nmpc::Impl::initial_guess(bool use_plan) {
  const int N = lay.N;
  State xn;
  if (use_plan && plan_valid) {
    X = Xplan;
    for (int b = 0; b < lay.nb; ++b) U.col(b) = Uplan.col(lay.block_start[b]);
    eps = eps_plan;
    y = yplan;
    qp_warm = true;
    X.col(0) = xhat;
    effective_inputs(U, V, false);
    pred.simulate(X.col(N - 1), V.col(lay.block_of[N - 1]), xn);
    X.col(N) = xn;
  } else {
    for (int b = 0; b < lay.nb; ++b) U.col(b) = uref.cwiseMax(umin).cwiseMin(umax);
    X.col(0) = xhat;
    effective_inputs(U, V, false);
    for (int k = 0; k < N; ++k) {
      pred.simulate(X.col(k), V.col(lay.block_of[k]), xn);
      X.col(k + 1) = xn;
    }
    eps = 0;
    y.setZero();
    qp_warm = false;
  }
}

void Nmpc::Impl::linearise() {
  State xn;
  effective_inputs(U, V, true);
  for (int k = 0; k < lay.N; ++k) {
    const int b = lay.block_of[k];
    pred.simulate_with_sensitivity(X.col(k), V.col(b), xn, S[k]);
    D.col(k) = xn - X.col(k + 1);
    if (play_on) {
      // Chain rule through the play: dF/dU_j = dF/dv dv_b/dU_j (diagonal per axis).
      Bg[k] = S[k].middleCols<3>(kNx + iu::gimbal);
      for (int i = 0; i < 3; ++i) S[k].col(kNx + iu::gimbal + i) *= Vd(i, b * lay.nb + b);
      lay.set_play_sensitivity(k, Bg[k], Vd);
    }
    lay.set_sensitivity(k, S[k]);
    const int r0 = lay.row_dyn + k * kNx;
    l.segment<kNx>(r0) = -D.col(k);
    u.segment<kNx>(r0) = -D.col(k);
  }
  if (condensed()) cond.condense_matrices(lay, S);  // depends on the sensitivities only (RTI: preparation)
}

void Nmpc::Impl::build_vectors() {
  const int N = lay.N, nb = lay.nb;
  q.setZero();
  for (int k = 1; k <= N; ++k)
    q.segment<kNy>(lay.x_off[k] + ix::omega) =
        2.0 * qy.cwiseProduct(X.col(k).segment<kNy>(ix::omega) - R.col(k - 1));
  for (int b = 0; b < nb; ++b) {
    const Vec4 Ub = U.col(b);
    const Vec4 prev = b == 0 ? uprev : Vec4(U.col(b - 1));
    Vec4 g = 2.0 * lay.block_len[b] * ru.cwiseProduct(Ub - uref) + 2.0 * rdu.cwiseProduct(Ub - prev);
    if (b + 1 < nb) g -= 2.0 * rdu.cwiseProduct(Vec4(U.col(b + 1)) - Ub);
    q.segment<kNu>(lay.u_off[b]) = g;
    l.segment<kNu>(lay.row_box + b * kNu) = umin - Ub;
    u.segment<kNu>(lay.row_box + b * kNu) = umax - Ub;
    const Vec3 act = (Ub - prev).head<3>();
    l.segment<kRateRows>(lay.row_rate + b * kRateRows) = -rate_step - act;
    u.segment<kRateRows>(lay.row_rate + b * kRateRows) = rate_step - act;
  }
  q(lay.eps_off) = 2.0 * s.weights.slack * eps;
  l.segment<kNx>(lay.row_init) = xhat - X.col(0);
  u.segment<kNx>(lay.row_init) = xhat - X.col(0);
  const Vec3& wmax = s.omega_abs_max_rad_s;
  const Vec2& vmax = s.velocity_horizontal_abs_max_m_s;
  for (int k = 1; k <= N; ++k) {
    const int r0 = lay.row_soft + (k - 1) * kSoftRows;
    for (int i = 0; i < 3; ++i) {
      const double w = X(ix::omega + i, k);
      l(r0 + i) = -kInf;
      u(r0 + i) = wmax(i) - (w - eps);
      l(r0 + 3 + i) = -wmax(i) - (w + eps);
      u(r0 + 3 + i) = kInf;
    }
    l(r0 + 6) = -kInf;
    u(r0 + 6) = s.position_down_max_m - (X(ix::pos + 2, k) - eps);
    for (int i = 0; i < 2; ++i) {
      const double v = X(ix::vel + i, k);
      l(r0 + 7 + i) = -kInf;
      u(r0 + 7 + i) = vmax(i) - (v - eps);
      l(r0 + 9 + i) = -vmax(i) - (v + eps);
      u(r0 + 9 + i) = kInf;
    }
  }
  l(lay.row_eps) = -eps;
  u(lay.row_eps) = kInf;
}

double Nmpc::Impl::cost(const MatX& Xc, const MatX& Uc, double e) const {
  double J = 0;
  for (int k = 1; k <= lay.N; ++k)
    J += (Xc.col(k).segment<kNy>(ix::omega) - R.col(k - 1)).cwiseAbs2().dot(qy);
  for (int b = 0; b < lay.nb; ++b) {
    const Vec4 Ub = Uc.col(b);
    const Vec4 prev = b == 0 ? uprev : Vec4(Uc.col(b - 1));
    J += lay.block_len[b] * (Ub - uref).cwiseAbs2().dot(ru) + (Ub - prev).cwiseAbs2().dot(rdu);
  }
  return J + s.weights.slack * e * e;
}

void Nmpc::Impl::multiply_A(const VecX& v, VecX& out) const {
  out.setZero();
  const int* outer = lay.A.outerIndexPtr();
  const int* inner = lay.A.innerIndexPtr();
  const double* val = lay.A.valuePtr();
  for (int j = 0; j < lay.n; ++j) {
    const double vj = v(j);
    for (int p = outer[j]; p < outer[j + 1]; ++p) out(inner[p]) += val[p] * vj;
  }
}

void Nmpc::Impl::kkt_residual(const VecX& mult, double& stat, double& primal, double& comp) {
  // Stationarity of the NLP Lagrangian: grad f + J' y (J = A at the iterate).
  const int* outer = lay.A.outerIndexPtr();
  const int* inner = lay.A.innerIndexPtr();
  const double* val = lay.A.valuePtr();
  stat = 0;
  for (int j = 0; j < lay.n; ++j) {
    double g = q(j);
    for (int p = outer[j]; p < outer[j + 1]; ++p) g += val[p] * mult(inner[p]);
    grad(j) = g;
    stat = std::max(stat, std::abs(g));
  }
  // In delta form the iterate is dz = 0: a row violates by max(l, -u, 0).
  primal = 0;
  comp = 0;
  for (int i = 0; i < lay.m; ++i) {
    primal = std::max(primal, std::max(l(i), -u(i)));
    if (i < lay.row_box) continue;  // equality rows: no complementarity
    const double yi = mult(i);
    double c = 0;
    if (yi > 0) c = u(i) >= 0.5 * kInf ? yi : yi * std::max(u(i), 0.0);
    else if (yi < 0) c = l(i) <= -0.5 * kInf ? -yi : -yi * std::max(-l(i), 0.0);
    comp = std::max(comp, c);
  }
}

}  // namespace vtvl
