// ODE integrators: Dormand-Prince 5(4) with adaptive step and error control
// (Hairer, Norsett & Wanner, "Solving ODEs I", II.4), and fixed-step RK4.
// Templated on the right-hand side f(t, x, dx); work vectors are allocated in
// setup(), never in integrate().
#pragma once
#include <cmath>
#include <functional>
#include <limits>

#include "vtvl/types.hpp"

namespace vtvl {

struct Dp54Settings {
  double rtol = 1e-6;                                       // relative tolerance [-]
  double atol = 1e-9;                                       // absolute tolerance (all components)
  double h_initial = 0;                                     // first step [s]; 0 = automatic
  double h_min = 1e-12;                                     // smallest step before failure [s]
  double h_max = std::numeric_limits<double>::infinity();   // largest step [s]
  long max_steps = 10000000;                                // steps per integrate() call
  double safety = 0.9;                                      // step-size safety factor
  double fac_min = 0.2;                                     // step shrink bound
  double fac_max = 10.0;                                    // step growth bound
};

struct IntegratorStats {
  long steps_accepted = 0;   // accepted steps
  long steps_rejected = 0;   // rejected steps
  long rhs_evaluations = 0;  // calls of f
};

enum class IntegratorStatus { ok, step_too_small, too_many_steps, non_finite };
const char* to_string(IntegratorStatus s);

class DormandPrince54 {
 public:
  using Rhs = std::function<void(double, const VecX&, VecX&)>;

  // Allocates the stage vectors for dimension n; atol_vector (optional, size n)
  // overrides the scalar atol per component.
  void setup(int n, const Dp54Settings& settings, const VecX& atol_vector = VecX());
  const Dp54Settings& settings() const { return s_; }
  const IntegratorStats& stats() const { return stats_; }
  double step_size() const { return h_; }
  // Forget the FSAL stage (after a discontinuity of f, e.g. a new command).
  void restart() { have_fsal_ = false; }

  // Integrates x from t0 to t1 (t1 > t0). `on_step(t_prev, x_prev, f_prev, t,
  // x, f)`, if given, is called after each accepted step (dense output by
  // cubic Hermite interpolation uses these).
  template <class F, class OnStep>
  IntegratorStatus integrate(F&& f, double t0, double t1, VecX& x, OnStep&& on_step);
  template <class F>
  IntegratorStatus integrate(F&& f, double t0, double t1, VecX& x) {
    return integrate(f, t0, t1, x, [](double, const VecX&, const VecX&, double, const VecX&, const VecX&) {});
  }

 private:
  double error_norm(const VecX& x0, const VecX& x1) const;
  template <class F>
  double initial_step(F& f, double t0, const VecX& x, double t1);

  Dp54Settings s_;
  VecX atol_vec_;
  VecX k1_, k2_, k3_, k4_, k5_, k6_, k7_, xs_, xn_, err_;
  double h_ = 0;
  bool have_fsal_ = false;
  IntegratorStats stats_;
};

// Classical fixed-step RK4 over [t0, t1] in `steps` equal steps.
class Rk4 {
 public:
  void setup(int n);
  template <class F>
  void integrate(F&& f, double t0, double t1, int steps, VecX& x);

 private:
  VecX k1_, k2_, k3_, k4_, xs_;
};

// Cubic Hermite interpolation between (t0, x0, f0) and (t1, x1, f1) at t.
void hermite_interpolate(double t0, const VecX& x0, const VecX& f0, double t1, const VecX& x1, const VecX& f1,
                         double t, VecX& out);

// ---- implementation -------------------------------------------------------

namespace dp54 {
// Dormand-Prince 5(4) tableau.
constexpr double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
constexpr double a21 = 1.0 / 5;
constexpr double a31 = 3.0 / 40, a32 = 9.0 / 40;
constexpr double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
constexpr double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729;
constexpr double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                 a65 = -5103.0 / 18656;
constexpr double a71 = 35.0 / 384, a73 = 500.0 / 1113, a74 = 125.0 / 192, a75 = -2187.0 / 6784, a76 = 11.0 / 84;
// error coefficients: b5 - b4
constexpr double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200, e6 = 22.0 / 525,
                 e7 = -1.0 / 40;
}  // namespace dp54

template <class F>
double DormandPrince54::initial_step(F& f, double t0, const VecX& x, double t1) {
  // Hairer's starting-step heuristic (Solving ODEs I, II.4).
  const int n = static_cast<int>(x.size());
  double d0 = 0, d1 = 0;
  for (int i = 0; i < n; ++i) {
    const double sc = (atol_vec_.size() ? atol_vec_(i) : s_.atol) + s_.rtol * std::abs(x(i));
    d0 += (x(i) / sc) * (x(i) / sc);
    d1 += (k1_(i) / sc) * (k1_(i) / sc);
  }
  d0 = std::sqrt(d0 / n);
  d1 = std::sqrt(d1 / n);
  double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  h0 = std::min(h0, t1 - t0);
  xs_ = x + h0 * k1_;
  f(t0 + h0, xs_, k2_);
  ++stats_.rhs_evaluations;
  double d2 = 0;
  for (int i = 0; i < n; ++i) {
    const double sc = (atol_vec_.size() ? atol_vec_(i) : s_.atol) + s_.rtol * std::abs(x(i));
    const double v = (k2_(i) - k1_(i)) / sc;
    d2 += v * v;
  }
  d2 = std::sqrt(d2 / n) / h0;
  const double h1 = std::max(d1, d2) <= 1e-15 ? std::max(1e-6, h0 * 1e-3) : std::pow(0.01 / std::max(d1, d2), 0.2);
  return std::min({100 * h0, h1, s_.h_max});
}

template <class F, class OnStep>
IntegratorStatus DormandPrince54::integrate(F&& f, double t0, double t1, VecX& x, OnStep&& on_step) {
  using namespace dp54;
  if (!(t1 > t0)) return IntegratorStatus::ok;
  double t = t0;
  if (!have_fsal_) {
    f(t, x, k1_);
    ++stats_.rhs_evaluations;
    have_fsal_ = true;
  }
  if (h_ <= 0) h_ = s_.h_initial > 0 ? s_.h_initial : initial_step(f, t0, x, t1);
  long steps = 0;
  while (t < t1) {
    if (++steps > s_.max_steps) return IntegratorStatus::too_many_steps;
    double h = std::min(h_, s_.h_max);
    bool last = false;
    // Land exactly on t1 (and avoid a sliver of a final step).
    if (t + h >= t1 || t + 1.01 * h >= t1) {
      h = t1 - t;
      last = true;
    }
    if (h < s_.h_min && !last) return IntegratorStatus::step_too_small;
    xs_ = x + h * (a21 * k1_);
    f(t + c2 * h, xs_, k2_);
    xs_ = x + h * (a31 * k1_ + a32 * k2_);
    f(t + c3 * h, xs_, k3_);
    xs_ = x + h * (a41 * k1_ + a42 * k2_ + a43 * k3_);
    f(t + c4 * h, xs_, k4_);
    xs_ = x + h * (a51 * k1_ + a52 * k2_ + a53 * k3_ + a54 * k4_);
    f(t + c5 * h, xs_, k5_);
    xs_ = x + h * (a61 * k1_ + a62 * k2_ + a63 * k3_ + a64 * k4_ + a65 * k5_);
    f(t + h, xs_, k6_);
    xn_ = x + h * (a71 * k1_ + a73 * k3_ + a74 * k4_ + a75 * k5_ + a76 * k6_);
    f(t + h, xn_, k7_);
    stats_.rhs_evaluations += 6;
    err_ = h * (e1 * k1_ + e3 * k3_ + e4 * k4_ + e5 * k5_ + e6 * k6_ + e7 * k7_);
    const double en = error_norm(x, xn_);
    if (!std::isfinite(en)) {
      if (h <= s_.h_min) return IntegratorStatus::non_finite;
      h_ = h * s_.fac_min;
      ++stats_.steps_rejected;
      continue;
    }
    if (en <= 1.0) {
      const double t_prev = t;
      t = last ? t1 : t + h;
      // x_prev and k1 (f at x_prev) are still intact here; swap in the new point.
      on_step(t_prev, x, k1_, t, xn_, k7_);
      x.swap(xn_);
      k1_.swap(k7_);  // FSAL
      ++stats_.steps_accepted;
      const double fac = en == 0 ? s_.fac_max : std::min(s_.fac_max, std::max(s_.fac_min, s_.safety * std::pow(en, -0.2)));
      // After a forced short last step keep the step the controller would have taken.
      h_ = last ? std::max(h_, h * fac) : h * fac;
    } else {
      ++stats_.steps_rejected;
      h_ = h * std::max(s_.fac_min, s_.safety * std::pow(en, -0.2));
      if (h_ < s_.h_min) return IntegratorStatus::step_too_small;
    }
  }
  return IntegratorStatus::ok;
}

template <class F>
void Rk4::integrate(F&& f, double t0, double t1, int steps, VecX& x) {
  const double h = (t1 - t0) / steps;
  for (int k = 0; k < steps; ++k) {
    const double t = t0 + k * h;
    f(t, x, k1_);
    xs_ = x + 0.5 * h * k1_;
    f(t + 0.5 * h, xs_, k2_);
    xs_ = x + 0.5 * h * k2_;
    f(t + 0.5 * h, xs_, k3_);
    xs_ = x + h * k3_;
    f(t + h, xs_, k4_);
    x += (h / 6.0) * (k1_ + 2.0 * k2_ + 2.0 * k3_ + k4_);
  }
}

}  // namespace vtvl
