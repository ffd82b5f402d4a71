// The flight plan and the mission manager (vtvl/mission.hpp): the plan keeps
// the speed and acceleration limits, reaches the waypoints, catches up with
// the schedule and ends in the terminal descent at the touchdown speed; the
// mission detects lift-off and touchdown from sensor samples alone, with the
// debounce, and cuts the engines after the idle time.
#include <gtest/gtest.h>

#include <algorithm>

#include "test_support.hpp"
#include "vtvl/mission.hpp"

using namespace vtvl;

namespace {
FlightPlan paper_plan(double hover_h = 1.0, double hover_s = 3.0) {
  const ScenarioParams s = vtvl_test::calm_scenario();
  const FlightPlanLimits lim{s.landing.max_speed_m_s, s.landing.max_acceleration_m_s2, s.landing.terminal_descent_speed_m_s};
  return FlightPlan(s.reference, lim, 0.6, 0.3, s.duration_s, hover_h, hover_s);
}
}  // namespace

TEST(FlightPlan, KeepsTheLimitsAndTheSchedule) {
  const ScenarioParams s = vtvl_test::calm_scenario();
  const FlightPlan p = paper_plan();
  double vmax = 0, amax = 0;
  const double dt = 0.01;
  for (double t = dt; t < 60; t += dt) {
    vmax = std::max(vmax, p.velocity(t).norm());
    // finite-difference acceleration of the position table
    const Vec3 a = (p.position(t + dt) - 2 * p.position(t) + p.position(t - dt)) / (dt * dt);
    if (p.position(t)(2) > 0.3 - 2e-3) continue;  // the table's last step into the final stop (far below the pad)
    amax = std::max(amax, a.norm());
    // the velocity is the derivative of the position
    EXPECT_LT((p.velocity(t) - (p.position(t + dt) - p.position(t - dt)) / (2 * dt)).norm(), 2e-2) << t;
    if (a.norm() > 1) ADD_FAILURE() << "acceleration " << a.norm() << " at " << t;
  }
  EXPECT_LE(vmax, s.landing.max_speed_m_s * (1 + 1e-6));
  EXPECT_LE(amax, s.landing.max_acceleration_m_s2 * 1.05);  // the table's finite differences
  // the take-off hover: 1 m above the pad after the climb
  EXPECT_NEAR(p.position(6.0)(2), -1.0, 1e-9);
  // back on Table 3's schedule at the hold: [0 0 -3] from 20 s to 40 s
  EXPECT_LT((p.position(20.0) - Vec3(0, 0, -3)).norm(), 1e-9);
  EXPECT_LT((p.position(40.0) - Vec3(0, 0, -3)).norm(), 1e-9);
  // the approach: 3 m at the schedule's 0.3 m/s, touchdown speed at and past the target
  EXPECT_NEAR(p.velocity(45.0)(2), 0.3, 1e-9);
  EXPECT_NEAR(p.arrival_s(), 50.0 + 0.3 / (2 * 0.5), 0.05);  // the ramp-up costs half its duration
  EXPECT_NEAR(p.velocity(p.arrival_s() + 0.2)(2), 0.3, 1e-9);
  EXPECT_NEAR(p.position(59.0)(2), 0.3, 1e-9);  // stops at max depth below the target
  EXPECT_EQ(p.velocity(59.0).norm(), 0.0);
}

TEST(FlightPlan, LandHereDescendsVerticallyAtTheTouchdownSpeed) {
  FlightPlan p = paper_plan();
  p.land_here(30.0, Vec3(1.0, -2.0, -2.5));
  EXPECT_LT((p.position(30.0) - Vec3(1.0, -2.0, -2.5)).norm(), 1e-9);
  EXPECT_NEAR(p.velocity(35.0)(2), 0.3, 1e-9);
  EXPECT_NEAR(p.position(35.0)(0), 1.0, 1e-12);
  EXPECT_NEAR(p.position(59.9)(2), 0.3, 1e-9);
}

namespace {
SensorSample legs(double t, int mask) {
  SensorSample s;
  s.t_s = t;
  s.kind = SensorKind::leg_contact;
  s.v[0] = mask ? 1 : 0;
  s.v[1] = mask;
  return s;
}
SensorSample alt(double t, double h, double valid = 1) {
  SensorSample s;
  s.t_s = t;
  s.kind = SensorKind::altimeter;
  s.v[0] = h;
  s.v[1] = valid;
  return s;
}
SensorSample gyro(double t, double w) {
  SensorSample s;
  s.t_s = t;
  s.kind = SensorKind::imu;
  s.v[0] = w;
  return s;
}
}  // namespace

TEST(MissionManager, DetectsLiftOffAndTouchdownFromTheSensorsWithDebounce) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  MissionParams mp;  // defaults: debounce 0.03 s, idle 1 s
  mp.throttle_ramp_s = 0.4;
  MissionManager m(mp, v.sensors);
  FlightPlan plan = paper_plan();
  m.start(0.0);
  EXPECT_EQ(m.phase(), MissionPhase::takeoff);
  std::vector<SensorSample> s;
  State x = State::Zero();
  x(ix::q) = std::sqrt(0.5);
  x(ix::q + 2) = std::sqrt(0.5);
  // Feet unload at 1.0 s and the altimeter climbs past 5 cm at 1.1 s.
  for (int k = 0; k <= 400; ++k) {
    const double t = 0.005 * k;
    s.push_back(legs(t, t < 1.0 ? 0xF : 0));
    if (k % 4 == 0) s.push_back(alt(t, t < 1.1 ? 0.02 : 0.2));
  }
  m.on_samples(s, 0);
  EXPECT_EQ(m.phase(), MissionPhase::flight);
  ASSERT_GE(m.events().size(), 2u);
  EXPECT_NEAR(m.events()[1].first, 1.1 + mp.touchdown_debounce_s, 0.0051);
  // Terminal descent from the plan's time on.
  x.segment<3>(ix::pos) = plan.position(plan.terminal_descent_start_s());
  x(ix::vel + 2) = 0.3;  // descending: the stall cue stays off
  m.on_control_instant(plan.terminal_descent_start_s(), x, plan);
  EXPECT_EQ(m.phase(), MissionPhase::terminal_descent);
  // A bounce shorter than the debounce is not a touchdown; a held contact is.
  s.clear();
  const double t0 = 50.0;
  for (int k = 0; k <= 400; ++k) {
    const double t = t0 + 0.005 * k;
    const bool contact = (t >= 50.1 && t < 50.115) || t >= 50.3;
    s.push_back(legs(t, contact ? 0x3 : 0));
    if (k % 4 == 0) s.push_back(alt(t, contact ? 0.01 : 0.1));
  }
  // Up to 50.5 s: touched down, not cut yet.
  const auto split = std::find_if(s.begin(), s.end(), [](const SensorSample& x) { return x.t_s > 50.5; });
  const size_t n_first = static_cast<size_t>(split - s.begin());
  std::vector<SensorSample> first(s.begin(), split);
  m.on_samples(first, 0);
  EXPECT_EQ(m.phase(), MissionPhase::touchdown);
  EXPECT_NEAR(m.touchdown_detected_s(), 50.3 + mp.touchdown_debounce_s, 0.0051);
  EXPECT_FALSE(m.controller_active());
  // The throttle ramps from its touchdown value to idle over throttle_ramp_s.
  const double td = m.touchdown_detected_s();
  EXPECT_DOUBLE_EQ(m.throttle_fraction(td - 1.0), 1.0);
  EXPECT_NEAR(m.throttle_fraction(td + 0.5 * mp.throttle_ramp_s), 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(m.throttle_fraction(td + mp.throttle_ramp_s + 0.01), 0.0);
  m.on_samples(s, n_first);
  // Idle for idle_time_s (the samples go on to 52 s), then the cut ...
  EXPECT_EQ(m.phase(), MissionPhase::engines_off);
  EXPECT_FALSE(m.engine_on());
  EXPECT_NEAR(m.engines_off_s(), m.touchdown_detected_s() + mp.idle_time_s, 0.0051);
  // ... then landed once the gyro is calm for 0.5 s.
  s.clear();
  for (int k = 0; k <= 400; ++k) s.push_back(gyro(52.0 + 0.005 * k, 0.001));
  m.on_samples(s, 0);
  EXPECT_EQ(m.phase(), MissionPhase::landed);
}

namespace {
// A mission past its lift-off (feet unloaded, altimeter at 0.5 m from 0.5 s).
MissionManager airborne_mission(const MissionParams& mp) {
  MissionManager m(mp, vtvl_test::paper_vehicle().sensors);
  m.start(0.0);
  m.on_samples({legs(0.5, 0), alt(0.5, 0.5), legs(0.6, 0), alt(0.6, 0.5)}, 0);
  return m;
}
}  // namespace

TEST(MissionManager, AbortsOnTheEstimatedTiltAndLandsHere) {
  MissionParams mp;
  MissionManager m = airborne_mission(mp);
  FlightPlan plan = paper_plan();
  ASSERT_EQ(m.phase(), MissionPhase::flight);
  State x = State::Zero();
  const double tilt = deg2rad(40);  // body x 40 deg from up
  x(ix::q) = std::cos((kPi / 2 - tilt) / 2);
  x(ix::q + 2) = std::sin((kPi / 2 - tilt) / 2);
  x.segment<3>(ix::pos) = Vec3(0.5, 0.2, -2.0);
  m.on_control_instant(10.0, x, plan);
  EXPECT_EQ(m.phase(), MissionPhase::abort);
  EXPECT_NE(m.abort_reason().find("tilt"), std::string::npos);
  EXPECT_NEAR(plan.position(10.0)(0), 0.5, 1e-12);  // landing where it is
  EXPECT_GT(plan.position(15.0)(2), -2.0);
}

// The second cue: the descent stalls on the feet with the thrust near the
// weight, so no switch closes (each foot under its threshold); the altimeter
// below its range and the EKF's descent rate below the stall speed for
// touchdown_stall_s is a touchdown. Still descending at the altimeter's
// contact reading is not.
TEST(MissionManager, DetectsAStalledDescentWithEveryLegSwitchOpen) {
  MissionParams mp;
  MissionManager m = airborne_mission(mp);
  FlightPlan plan = paper_plan();
  ASSERT_EQ(m.phase(), MissionPhase::flight);
  State x = State::Zero();
  x(ix::q) = std::sqrt(0.5);
  x(ix::q + 2) = std::sqrt(0.5);
  const double t_td = plan.terminal_descent_start_s();
  x.segment<3>(ix::pos) = plan.position(t_td);
  x(ix::vel + 2) = 0.3;
  m.on_control_instant(t_td, x, plan);
  ASSERT_EQ(m.phase(), MissionPhase::terminal_descent);
  // The altimeter reads below its range from 50.0 s; the EKF's descent rate
  // is 0.3 m/s until 50.5 s, then 0.02 m/s; the switches stay open.
  auto feed = [&](double from, double to) {
    std::vector<SensorSample> w;
    for (double t = from; t < to - 1e-9; t += 0.005) {
      w.push_back(legs(t, 0));
      w.push_back(alt(t, 0.0, -1));
    }
    m.on_samples(w, 0);
  };
  for (double t = 50.0; t < 50.45; t += 0.1) {
    m.on_control_instant(t, x, plan);
    feed(t, t + 0.1);
  }
  EXPECT_EQ(m.phase(), MissionPhase::terminal_descent);  // low but still descending
  x(ix::vel + 2) = 0.02;
  for (double t = 50.5; t < 51.0; t += 0.1) {
    m.on_control_instant(t, x, plan);
    feed(t, t + 0.1);
  }
  EXPECT_EQ(m.phase(), MissionPhase::touchdown);
  EXPECT_NEAR(m.touchdown_detected_s(), 50.5 + mp.touchdown_stall_s, 0.0051);
}
