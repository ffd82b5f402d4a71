// Integrators against analytic solutions.
#include <gtest/gtest.h>

#include "vtvl/integrators.hpp"

using namespace vtvl;

TEST(Integrators, Dp54MeetsToleranceOnHarmonicOscillator) {
  DormandPrince54 dp;
  Dp54Settings s;
  s.rtol = 1e-9;
  s.atol = 1e-12;
  dp.setup(2, s);
  VecX x(2);
  x << 1.0, 0.0;
  const double w = 3.0;
  auto f = [w](double, const VecX& y, VecX& d) {
    d(0) = y(1);
    d(1) = -w * w * y(0);
  };
  ASSERT_EQ(dp.integrate(f, 0.0, 10.0, x), IntegratorStatus::ok);
  EXPECT_NEAR(x(0), std::cos(w * 10.0), 1e-7);
  EXPECT_NEAR(x(1), -w * std::sin(w * 10.0), 3e-7);
  EXPECT_GT(dp.stats().steps_accepted, 10);
}

TEST(Integrators, Dp54StepsShrinkWithTolerance) {
  auto run = [](double rtol) {
    DormandPrince54 dp;
    Dp54Settings s;
    s.rtol = rtol;
    s.atol = rtol * 1e-3;
    dp.setup(1, s);
    VecX x(1);
    x << 1.0;
    dp.integrate([](double t, const VecX& y, VecX& d) { d(0) = -2.0 * t * y(0); }, 0.0, 3.0, x);
    return std::make_pair(std::abs(x(0) - std::exp(-9.0)), dp.stats().steps_accepted);
  };
  const auto loose = run(1e-5), strict = run(1e-10);
  EXPECT_LT(strict.first, loose.first);
  EXPECT_GT(strict.second, loose.second);
  // Fifth order: steps grow like tol^(-1/5); five decades -> about 10x.
  const double ratio = static_cast<double>(strict.second) / loose.second;
  EXPECT_GT(ratio, 5.0);
  EXPECT_LT(ratio, 20.0);
}

TEST(Integrators, Rk4IsFourthOrder) {
  auto err = [](int steps) {
    Rk4 rk;
    rk.setup(1);
    VecX x(1);
    x << 1.0;
    rk.integrate([](double, const VecX& y, VecX& d) { d(0) = y(0); }, 0.0, 1.0, steps, x);
    return std::abs(x(0) - std::exp(1.0));
  };
  const double ratio = err(20) / err(40);
  EXPECT_NEAR(ratio, 16.0, 1.0);
}

TEST(Integrators, HermiteInterpolationIsExactForCubics) {
  auto p = [](double t) { return 1 + 2 * t - t * t + 0.5 * t * t * t; };
  auto dp = [](double t) { return 2 - 2 * t + 1.5 * t * t; };
  VecX x0(1), f0(1), x1(1), f1(1), out(1);
  x0 << p(1.0);
  f0 << dp(1.0);
  x1 << p(2.0);
  f1 << dp(2.0);
  hermite_interpolate(1.0, x0, f0, 2.0, x1, f1, 1.3, out);
  EXPECT_NEAR(out(0), p(1.3), 1e-14);
}
