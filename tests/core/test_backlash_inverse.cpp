// The backlash inverse against the play operator it inverts: driven through
// an ideal play (p+ = clamp(p, m - hw, m + hw)) the gimbal side lands on the
// desired command to within the dead zone, for any sequence of commands.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "sim/backlash_inverse.hpp"

namespace vtvl {
namespace {

double play(double p, double m, double hw) { return std::clamp(p, m - hw, m + hw); }

TEST(BacklashInverse, PlayLandsOnTheDesiredCommandWithinTheDeadZone) {
  const Vec3 hw(deg2rad(1), deg2rad(2), deg2rad(2));
  const Vec3 lim(deg2rad(3), deg2rad(15), deg2rad(15));
  const double dz = deg2rad(0.05);
  BacklashInverse inv(hw, lim, dz);
  Input u0 = Input::Zero();
  inv.reset(u0);
  Vec3 p = Vec3::Zero();  // the true play (gimbal side), an independent replica
  std::mt19937_64 rng(7);
  std::normal_distribution<double> step(0.0, deg2rad(0.5));
  Vec3 d = Vec3::Zero();
  int reversals = 0;
  double prev_dir = 0;
  for (int k = 0; k < 5000; ++k) {
    Input u = Input::Zero();
    for (int i = 0; i < 3; ++i) {
      d(i) = std::clamp(d(i) + step(rng), -(lim(i) - hw(i)), lim(i) - hw(i));  // reachable range
      u(i) = d(i);
    }
    u(3) = 0.7;
    const Input c = inv.apply(u);
    EXPECT_EQ(c(3), 0.7);  // throttle untouched
    for (int i = 0; i < 3; ++i) {
      EXPECT_LE(std::abs(c(i)), lim(i) + 1e-15);
      p(i) = play(p(i), c(i), hw(i));  // motor reached its command before the next one
      EXPECT_LE(std::abs(p(i) - d(i)), dz + 1e-12) << "axis " << i << " step " << k;
    }
    const double dir = (c(1) - d(1)) > 0 ? 1 : -1;
    if (prev_dir != 0 && dir != prev_dir) ++reversals;
    prev_dir = dir;
  }
  EXPECT_GT(reversals, 100);  // the sequence did exercise direction changes
}

TEST(BacklashInverse, WithoutCompensationThePlayLagsByTheHalfWidth) {
  // The effect it removes: commanding the motor directly, a reversal leaves
  // the play a full half-width away from the command.
  const double hw = deg2rad(2);
  double p = 0;
  p = play(p, deg2rad(5), hw);  // up: play trails at 3 deg
  EXPECT_NEAR(p, deg2rad(3), 1e-15);
  p = play(p, deg2rad(4), hw);  // back down 1 deg: inside the gap, play stays
  EXPECT_NEAR(p, deg2rad(3), 1e-15);
  BacklashInverse inv(Vec3::Constant(hw), Vec3::Constant(deg2rad(15)), 0.0);
  Input u = Input::Zero();
  inv.reset(u);
  double q = 0;
  u(1) = deg2rad(5);
  q = play(q, inv.apply(u)(1), hw);
  EXPECT_NEAR(q, deg2rad(5), 1e-15);
  u(1) = deg2rad(4);
  q = play(q, inv.apply(u)(1), hw);
  EXPECT_NEAR(q, deg2rad(4), 1e-15);
}

TEST(BacklashInverse, MotorCommandClippedToTheActuatorLimit) {
  const Vec3 hw = Vec3::Constant(deg2rad(1));
  const Vec3 lim = Vec3::Constant(deg2rad(3));
  BacklashInverse inv(hw, lim, 0.0);
  Input u = Input::Zero();
  inv.reset(u);
  u(0) = deg2rad(3);  // at the limit: the motor cannot go past it
  const Input c = inv.apply(u);
  EXPECT_NEAR(c(0), deg2rad(3), 1e-15);
}

}  // namespace
}  // namespace vtvl
