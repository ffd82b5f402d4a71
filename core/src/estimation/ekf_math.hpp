// Small numeric helpers of the EKF: rotation vectors, the smooth play, the
// chi-square gate, a fixed-size matrix exponential and the Joseph update.
#pragma once
#include <cmath>
#include <limits>

#include <Eigen/Dense>

#include "vtvl/quaternion.hpp"
#include "vtvl/types.hpp"

namespace vtvl::ekf_detail {

inline Mat3 skew(const Vec3& a) {
  Mat3 S;
  S << 0, -a(2), a(1), a(2), 0, -a(0), -a(1), a(0), 0;
  return S;
}

// Unit quaternion of a rotation vector (exact).
inline Vec4 quat_exp(const Vec3& r) {
  const double a = r.norm();
  Vec4 q;
  if (a < 1e-8) {
    q << 1.0 - a * a / 8.0, 0.5 * r;
  } else {
    const double s = std::sin(0.5 * a) / a;
    q << std::cos(0.5 * a), s * r;
  }
  return q;
}

// Rotation vector of a unit quaternion, the shorter way round.
inline Vec3 quat_log(Vec4 q) {
  if (q(0) < 0) q = -q;
  const Vec3 v = q.tail<3>();
  const double s = v.norm();
  if (s < 1e-8) return 2.0 * v / std::max(q(0), 1e-300);
  return 2.0 * std::atan2(s, q(0)) / s * v;
}

inline Vec4 quat_conjugate(const Vec4& q) { return Vec4(q(0), -q(1), -q(2), -q(3)); }

// softplus_eps(x) = eps log(1 + exp(x / eps)), overflow-safe, and its slope.
inline double softplus(double x, double eps) {
  const double z = x / eps;
  return z > 30 ? x : (z < -30 ? 0.0 : eps * std::log1p(std::exp(z)));  // exp(-30) ~ 1e-13
}
// softplus_eps(x) and its slope logistic(x / eps) from one exponential.
inline void softplus_slope(double x, double eps, double& sp, double& slope) {
  const double z = x / eps;
  if (z > 30) {
    sp = x;
    slope = 1.0;
  } else if (z < -30) {
    sp = 0.0;
    slope = 0.0;
  } else {
    const double e = std::exp(z);
    sp = eps * std::log1p(e);
    slope = e / (1.0 + e);
  }
}
inline double logistic(double x, double eps) {
  const double z = x / eps;
  if (z > 30) return 1.0;
  if (z < -30) return 0.0;
  return z >= 0 ? 1.0 / (1.0 + std::exp(-z)) : std::exp(z) / (1.0 + std::exp(z));
}

// Chi-square quantile with k degrees of freedom at the normal quantile z
// (Wilson-Hilferty: k (1 - 2/(9k) + z sqrt(2/(9k)))^3).
inline double chi2_quantile_wh(int k, double z) {
  const double a = 2.0 / (9.0 * k);
  const double c = 1.0 - a + z * std::sqrt(a);
  return k * c * c * c;
}

// exp(A) of a small fixed-size matrix: scaling and squaring with a Taylor
// series of degree 12 (A h is small for the servo and flex stages).
template <int N>
Eigen::Matrix<double, N, N> expm(const Eigen::Matrix<double, N, N>& A) {
  using M = Eigen::Matrix<double, N, N>;
  const double norm = A.cwiseAbs().rowwise().sum().maxCoeff();
  int s = 0;
  while (norm / std::ldexp(1.0, s) > 0.25 && s < 60) ++s;
  const M B = A / std::ldexp(1.0, s);
  M E = M::Identity(), term = M::Identity();
  for (int k = 1; k <= 12; ++k) {
    term = (term * B / k).eval();
    E += term;
  }
  for (int k = 0; k < s; ++k) E = (E * E).eval();
  return E;
}

// A measurement update in Joseph form on the block covariance P (N) with
// residual r (M), Jacobian H and noise R. Gated on the NIS unless `force`;
// returns whether it was applied, writes the NIS and the correction dx.
template <int N, int M>
bool joseph_update(Eigen::Matrix<double, N, N>& P, const Eigen::Matrix<double, M, N>& H,
                   const Eigen::Matrix<double, M, M>& R, const Eigen::Matrix<double, M, 1>& r, double gate,
                   bool force, double& nis, Eigen::Matrix<double, N, 1>& dx) {
  const Eigen::Matrix<double, N, M> PHt = P * H.transpose();
  const Eigen::Matrix<double, M, M> S = H * PHt + R;
  const Eigen::LLT<Eigen::Matrix<double, M, M>> llt(S);
  if (llt.info() != Eigen::Success) {
    nis = std::numeric_limits<double>::infinity();
    return false;
  }
  nis = r.dot(llt.solve(r));
  if (!std::isfinite(nis)) return false;
  if (nis > gate && !force) return false;
  const Eigen::Matrix<double, N, M> K = llt.solve(PHt.transpose()).transpose();
  dx = K * r;
  // Joseph form (I - K H) P (I - K H)' + K R K', evaluated through the
  // low-rank factors: A = P - K (H P), then A - (A H') K'.
  const Eigen::Matrix<double, N, N> A = P - K.lazyProduct(PHt.transpose());
  const Eigen::Matrix<double, N, M> AHt = A.lazyProduct(H.transpose());
  P = A - AHt.lazyProduct(K.transpose()) + K.lazyProduct(R).lazyProduct(K.transpose());
  P = (0.5 * (P + P.transpose())).eval();
  return true;
}

// Makes a symmetric block positive definite again if its Cholesky factor
// fails (eigenvalues floored); returns whether it had to.
template <int N>
bool repair_spd(Eigen::Matrix<double, N, N>& P) {
  P = (0.5 * (P + P.transpose())).eval();
  Eigen::LLT<Eigen::Matrix<double, N, N>> llt(P);
  if (llt.info() == Eigen::Success) return false;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> es(P);
  Eigen::Matrix<double, N, 1> lam = es.eigenvalues();
  const double floor = 1e-18 + 1e-12 * std::max(0.0, lam.cwiseAbs().maxCoeff());
  for (int i = 0; i < N; ++i) lam(i) = std::max(lam(i), floor);
  P = es.eigenvectors() * lam.asDiagonal() * es.eigenvectors().transpose();
  P = (0.5 * (P + P.transpose())).eval();
  return true;
}

}  // namespace vtvl::ekf_detail
