// The smooth gimbal play of the NMPC prediction (II-naive, see nmpc.hpp):
// v = g(p, u) = p + sp(u - hw - p) - sp(p - u - hw), sp(z) = eps ln(1 + e^{z/eps}),
// a smooth clamp of p into [u - hw, u + hw], and its derivatives. hw = 0
// gives v = u exactly (derivatives 0 in p, 1 in u). Allocation-free.
#pragma once
#include <algorithm>
#include <cmath>

namespace vtvl::nmpc {

// Numerically stable softplus of width eps and its derivative (the logistic).
inline double softplus_eps(double z, double eps) {
  const double t = z / eps;
  return eps * (std::max(t, 0.0) + std::log1p(std::exp(-std::abs(t))));
}
inline double logistic_eps(double z, double eps) {
  const double t = z / eps;
  if (t >= 0) return 1.0 / (1.0 + std::exp(-t));
  const double e = std::exp(t);
  return e / (1.0 + e);
}

// v = g(p, u), dv_dp = dg/dp, dv_du = dg/du.
inline double smooth_play(double p, double u, double hw, double eps, double& dv_dp, double& dv_du) {
  if (!(hw > 0)) {
    dv_dp = 0;
    dv_du = 1;
    return u;
  }
  const double a = u - hw - p, b = p - u - hw;
  const double sa = logistic_eps(a, eps), sb = logistic_eps(b, eps);
  dv_du = sa + sb;
  dv_dp = 1.0 - sa - sb;
  return p + softplus_eps(a, eps) - softplus_eps(b, eps);
}

// The exact play operator: p clamped into [u - hw, u + hw].
inline double exact_play(double p, double u, double hw) { return std::min(u + hw, std::max(u - hw, p)); }

}  // namespace vtvl::nmpc
