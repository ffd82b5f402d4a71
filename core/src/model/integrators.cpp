// Non-template parts of the integrators.
#include "vtvl/integrators.hpp"

namespace vtvl {

const char* to_string(IntegratorStatus s) {
  switch (s) {
    case IntegratorStatus::ok: return "ok";
    case IntegratorStatus::step_too_small: return "step_too_small";
    case IntegratorStatus::too_many_steps: return "too_many_steps";
    case IntegratorStatus::non_finite: return "non_finite";
  }
  return "unknown";
}

void DormandPrince54::setup(int n, const Dp54Settings& settings, const VecX& atol_vector) {
  s_ = settings;
  atol_vec_ = atol_vector;
  for (VecX* v : {&k1_, &k2_, &k3_, &k4_, &k5_, &k6_, &k7_, &xs_, &xn_, &err_}) v->setZero(n);
  h_ = 0;
  have_fsal_ = false;
  stats_ = IntegratorStats{};
}

double DormandPrince54::error_norm(const VecX& x0, const VecX& x1) const {
  // RMS of the error scaled by atol + rtol max(|x0|, |x1|) (Hairer II.4).
  const int n = static_cast<int>(x0.size());
  double acc = 0;
  for (int i = 0; i < n; ++i) {
    const double sc = (atol_vec_.size() ? atol_vec_(i) : s_.atol) + s_.rtol * std::max(std::abs(x0(i)), std::abs(x1(i)));
    const double v = err_(i) / sc;
    acc += v * v;
  }
  return std::sqrt(acc / n);
}

void Rk4::setup(int n) {
  for (VecX* v : {&k1_, &k2_, &k3_, &k4_, &xs_}) v->setZero(n);
}

void hermite_interpolate(double t0, const VecX& x0, const VecX& f0, double t1, const VecX& x1, const VecX& f1,
                         double t, VecX& out) {
  const double h = t1 - t0;
  const double s = (t - t0) / h;
  const double h00 = (1 + 2 * s) * (1 - s) * (1 - s);
  const double h10 = s * (1 - s) * (1 - s);
  const double h01 = s * s * (3 - 2 * s);
  const double h11 = s * s * (s - 1);
  out = h00 * x0 + (h10 * h) * f0 + h01 * x1 + (h11 * h) * f1;
}

}  // namespace vtvl
