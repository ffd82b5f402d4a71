// The parts of the plant's right-hand side (plant/plant_parts.hpp), each
// alone against a formula written out here: eq. 5 and its inverse, thrust of
// a known throttle state (eqs. 4-6), the thrust direction of a gimbal angle
// (eq. 2), drag, the contact force of a known penetration, point-mass
// gravity with the centrifugal and Coriolis terms in ECEF, and the actuator
// derivatives (command filter, eq. 10, backlash, rate limit).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>
#include <cmath>

#include "plant/plant_parts.hpp"
#include "test_support.hpp"
#include "vtvl/earth.hpp"
#include "vtvl/throttle_map.hpp"

namespace {

using namespace vtvl;
namespace pp = vtvl::plant_parts;

// ---- eq. 5 ----

TEST(ThrottleMap, KnownValueRoundTripAndEnds) {
  // sigma(0.6) for ke = 5: (e^3 - 1) / (e^5 - 1) = 19.0855369232 / 147.4131591026
  EXPECT_NEAR(effective_throttle(5.0, 0.6), 0.129469696188, 1e-11);
  EXPECT_EQ(effective_throttle(5.0, 0.0), 0.0);
  EXPECT_NEAR(effective_throttle(5.0, 1.0), 1.0, 1e-15);
  for (double ke : {0.5, 2.0, 5.0, 8.0})
    for (double xi = 0.0; xi <= 1.0; xi += 0.05) {
      EXPECT_NEAR(throttle_state_for(ke, effective_throttle(ke, xi)), xi, 1e-13) << ke << " " << xi;
      const double h = 1e-6;
      const double fd = (effective_throttle(ke, xi + h) - effective_throttle(ke, xi - h)) / (2 * h);
      if (xi > h) {
        EXPECT_NEAR(effective_throttle_slope(ke, xi), fd, 1e-6 * (1 + fd));
      }
    }
}

TEST(ThrottleMap, ClampsTheSameEverywhere) {
  // sigma floored at 0 below xi = 0, slope 0 there; the inverse takes sigma within [0, 1].
  EXPECT_EQ(effective_throttle(5.0, -0.3), 0.0);
  EXPECT_EQ(effective_throttle_slope(5.0, -0.3), 0.0);
  EXPECT_GT(effective_throttle_slope(5.0, 0.0), 0.0);
  EXPECT_EQ(throttle_state_for(5.0, -0.2), 0.0);
  EXPECT_EQ(throttle_state_for(5.0, 1.7), throttle_state_for(5.0, 1.0));
  EXPECT_NEAR(throttle_state_for(5.0, 1.0), 1.0, 1e-15);
}

TEST(ThrottleMap, AutoDiffGivesTheValueAndTheSlope) {
  using Ad = Eigen::AutoDiffScalar<Eigen::Matrix<double, 2, 1>>;
  for (double xi : {-0.2, 0.1, 0.7}) {
    const Ad s = effective_throttle<Ad>(5.0, Ad(xi, 2, 0));
    EXPECT_EQ(s.value(), effective_throttle(5.0, xi));
    EXPECT_NEAR(s.derivatives()(0), effective_throttle_slope(5.0, xi), 1e-12);
    EXPECT_EQ(s.derivatives()(1), 0.0);
  }
}

// ---- propulsion ----

PlantConfig bare_config() {
  PlantConfig c;  // ideal: no lag, no play, no compliance
  c.throttle_ke = 5;
  c.throttle_kc = 20;
  return c;
}

TEST(PlantParts, ThrustOfAKnownThrottleStateAlongTheGimbal) {
  const VehicleParams veh = vtvl_test::paper_vehicle();
  const PlantConfig cfg = bare_config();
  const std::vector<EngineGeometry> one{{Vec3(-0.5, 0.1, 0.0), Mat3::Identity()}};
  const double sigma = effective_throttle(5.0, 0.6);
  const double T = 0.129469696188 * veh.thrust_max_each_N;  // eq. 6
  pp::Propulsion p = pp::propulsion(cfg, veh, one, Mat3::Identity(), sigma, 1.0, true, 5.0, Vec3::Zero(), Vec3::Zero());
  EXPECT_NEAR(p.thrust_each, T, 1e-9 * T);
  EXPECT_NEAR(p.force_body(0), T, 1e-9 * T);
  EXPECT_EQ(p.force_body(1), 0.0);
  EXPECT_EQ(p.force_body(2), 0.0);
  // r x F with r = (-0.5, 0.1, 0), F = (T, 0, 0): (0, 0, -0.1 T)
  EXPECT_NEAR(p.moment_body(2), -0.1 * T, 1e-9 * T);
  EXPECT_NEAR(p.fuel_flow, veh.fuel_idle_kg_s + veh.fuel_per_thrust_kg_per_N_s * T, 1e-12);
  // A gimbal angle a about y turns the thrust to (cos a, 0, -sin a) (eq. 2).
  const double a = 0.05;
  p = pp::propulsion(cfg, veh, one, Mat3::Identity(), sigma, 1.0, true, 5.0, Vec3(0, a, 0), Vec3::Zero());
  EXPECT_NEAR(p.force_body(0), T * std::cos(a), 1e-9 * T);
  EXPECT_NEAR(p.force_body(2), -T * std::sin(a), 1e-9 * T);
  // Ground effect T (1 + g e^(-h / s)), no fuel no thrust, a cut engine burns nothing.
  PlantConfig ge = cfg;
  ge.ground_effect_gain = 0.2;
  ge.ground_effect_height_m = 0.5;
  p = pp::propulsion(ge, veh, one, Mat3::Identity(), sigma, 1.0, true, 0.25, Vec3::Zero(), Vec3::Zero());
  EXPECT_NEAR(p.thrust_each, T * (1 + 0.2 * std::exp(-0.5)), 1e-9 * T);
  p = pp::propulsion(cfg, veh, one, Mat3::Identity(), sigma, 0.0, true, 5.0, Vec3::Zero(), Vec3::Zero());
  EXPECT_EQ(p.thrust_each, 0.0);
  EXPECT_EQ(p.fuel_flow, 0.0);
  p = pp::propulsion(cfg, veh, one, Mat3::Identity(), sigma, 1.0, false, 5.0, Vec3::Zero(), Vec3::Zero());
  EXPECT_EQ(p.fuel_flow, 0.0);
}

// ---- drag ----

TEST(PlantParts, DragIsQuadraticPerAxisAtTheCentreOfPressure) {
  const Vec3 cda(0.02, 0.05, 0.07), v(3, -4, 0), arm(0.3, 0, 0);
  const pp::BodyDrag d = pp::body_drag(1.2, cda, v, arm);
  // |v| = 5: F_i = -1/2 1.2 CdA_i 5 v_i
  EXPECT_NEAR(d.force_body(0), -0.5 * 1.2 * 0.02 * 5 * 3, 1e-15);
  EXPECT_NEAR(d.force_body(1), -0.5 * 1.2 * 0.05 * 5 * -4, 1e-15);
  EXPECT_EQ(d.force_body(2), 0.0);
  // arm x F = (0.3, 0, 0) x (Fx, Fy, 0) = (0, 0, 0.3 Fy)
  EXPECT_NEAR(d.moment_body(2), 0.3 * d.force_body(1), 1e-15);
  EXPECT_EQ(d.moment_body(0), 0.0);
}

// ---- ground contact ----

TEST(PlantParts, ContactForceOfAKnownPenetration) {
  const pp::Feet feet{{Vec3(0, 0, 0.5)}, 1000.0, 10.0, 0.5, 0.01};
  const Vec3 v(0.3, 0, 0.1);
  // The foot at NED down 0.5 over ground at 0.48: 0.02 m in, sinking at 0.1 m/s.
  pp::Contact c = pp::ground_contact(feet, Vec3::Zero(), v, Mat3::Identity(), Vec3::Zero(), Vec3::Zero(), 0.48);
  const double fn = 1000 * 0.02 + 10 * 0.1;
  EXPECT_TRUE(c.contact);
  EXPECT_NEAR(c.foot_normal_N[0], fn, 1e-12);
  EXPECT_NEAR(c.force_ned(2), -fn, 1e-12);
  EXPECT_NEAR(c.force_ned(0), -0.5 * fn * 0.3 / std::sqrt(0.09 + 1e-4), 1e-12);
  EXPECT_EQ(c.force_ned(1), 0.0);
  // r x F with r = (0, 0, 0.5): (-0.5 Fy, 0.5 Fx, 0)
  EXPECT_NEAR(c.moment_body(1), 0.5 * c.force_ned(0), 1e-12);
  EXPECT_NEAR(pp::feet_height(feet, Vec3::Zero(), Mat3::Identity(), Vec3::Zero(), 0.48), -0.02, 1e-15);
  // Clear of the ground, or rising fast enough that the damper would pull: no force.
  c = pp::ground_contact(feet, Vec3::Zero(), v, Mat3::Identity(), Vec3::Zero(), Vec3::Zero(), 0.6);
  EXPECT_FALSE(c.contact);
  c = pp::ground_contact(feet, Vec3::Zero(), Vec3(0, 0, -3), Mat3::Identity(), Vec3::Zero(), Vec3::Zero(), 0.48);
  EXPECT_FALSE(c.contact);
  EXPECT_EQ(c.force_ned.norm(), 0.0);
}

// ---- ECEF motion ----

TEST(PlantParts, PointMassGravityCentrifugalAndCoriolisOnTheEquator) {
  PlantConfig cfg = bare_config();
  cfg.j2 = false;
  pp::EcefFrame f;
  const double a = wgs84::kSemiMajorAxis_m, W = wgs84::kEarthRate_rad_s;
  f.site_ecef_m = Vec3(a, 0, 0);
  f.earth_rate_ecef = Vec3(0, 0, W);
  const Vec3 v(0, 100, 0);  // eastward on the equator
  const Vec3 acc = pp::ecef_acceleration(cfg, f, Vec3::Zero(), v, Vec3::Zero(), 10.0);
  // -GM / a^2 + W^2 a (centrifugal) + 2 W 100 (Coriolis: -2 W e_z x 100 e_y)
  EXPECT_NEAR(acc(0), -wgs84::kGm_m3_s2 / (a * a) + W * W * a + 2 * W * 100, 1e-12);
  EXPECT_NEAR(acc(1), 0.0, 1e-15);
  EXPECT_NEAR(acc(2), 0.0, 1e-15);
  // Without the Earth's rotation: point mass alone; the applied force over the mass through R_ned_to_ecef.
  cfg.earth_rotation = false;
  f.R_ned_to_ecef << 0, 0, -1, 0, 1, 0, 1, 0, 0;  // down = -x on the equator at longitude 0
  const Vec3 acc2 = pp::ecef_acceleration(cfg, f, Vec3::Zero(), v, Vec3(0, 0, -50), 10.0);
  EXPECT_NEAR(acc2(0), -wgs84::kGm_m3_s2 / (a * a) + 5.0, 1e-12);
  // Flat Earth: constant gravity along site down; no gravity: the force alone.
  cfg.flat_earth = true;
  f.flat_gravity_m_s2 = 9.8;
  EXPECT_NEAR((pp::ecef_acceleration(cfg, f, Vec3(1, 2, 3), v, Vec3::Zero(), 10.0) - Vec3(-9.8, 0, 0)).norm(), 0, 1e-15);
  cfg.gravity = false;
  EXPECT_NEAR((pp::ecef_acceleration(cfg, f, Vec3(1, 2, 3), v, Vec3(0, 10, 0), 10.0) - Vec3(0, 1, 0)).norm(), 0, 1e-15);
}

// ---- actuators ----

TEST(PlantParts, ActuatorInputClampsAtTravelAndIdle) {
  const VehicleParams veh = vtvl_test::paper_vehicle();
  const Vec3 lim = veh.motor_travel_limits_rad;
  const PlantConfig with_motor = make_plant_config(veh, "mismatch");
  const Input u = pp::actuator_input(veh, with_motor, Input(10, -10, 0.01, 0.3), 0.0, true);
  EXPECT_EQ(u(0), lim(0));
  EXPECT_EQ(u(1), -lim(1));
  EXPECT_EQ(u(2), 0.01);
  EXPECT_EQ(u(3), veh.idle_throttle);  // a running engine does not go below idle
  EXPECT_EQ(pp::actuator_input(veh, with_motor, Input(0, 0, 0, 0.3), 0.7, false)(3), 0.0);
  // no motor (the ideal plant): the command as it is
  const Input free = pp::actuator_input(veh, make_plant_config(veh, "ideal"), Input(10, -10, 0.01, 0.3), 0.5, true);
  EXPECT_EQ(free(0), 10.0);
  EXPECT_EQ(free(1), -10.0);
}

TEST(PlantParts, ActuatorDerivativesOfFilterServoPlayAndRateLimit) {
  PlantConfig cfg = bare_config();
  cfg.command_filter_cutoff_hz = 50;
  cfg.servo[1] = ServoParams{8.0, 0.6};
  VecX x = VecX::Zero(px::n), dx = VecX::Zero(px::n);
  x(px::cmd + 1) = 0.01;
  x(px::play + 1) = 0.02;
  x(px::gimbal + 1) = 0.015;
  x(px::gimbal_rate + 1) = 0.1;
  const Input u(0, 0.03, 0, 0.5);
  const Vec3 acc = pp::actuator_derivatives(cfg, u, x, dx);
  EXPECT_NEAR(dx(px::cmd + 1), (0.03 - 0.01) * 2 * kPi * 50, 1e-12);
  const double wn = 2 * kPi * 8.0;
  EXPECT_NEAR(acc(1), wn * wn * (0.02 - 0.015) - 2 * 0.6 * wn * 0.1, 1e-12);  // eq. 10
  EXPECT_EQ(dx(px::gimbal_rate + 1), acc(1));
  EXPECT_EQ(dx(px::gimbal + 1), 0.1);
  EXPECT_EQ(dx(px::motor + 1), dx(px::cmd + 1));  // no lag: the motor is the filtered command
  // Backlash: inside the play the gimbal side does not move; on the flank it follows the motor.
  cfg.backlash = true;
  cfg.backlash_half_width_rad = Vec3::Constant(0.005);
  x(px::motor + 1) = 0.021;  // gap 0.001 < half-width
  pp::actuator_derivatives(cfg, u, x, dx);
  EXPECT_EQ(dx(px::play + 1), 0.0);
  x(px::motor + 1) = 0.025;  // on the flank, pushing
  pp::actuator_derivatives(cfg, u, x, dx);
  EXPECT_EQ(dx(px::play + 1), dx(px::motor + 1));
  // Rate limit on the motor.
  cfg.motor_rate_limit = true;
  cfg.motor_rate_limit_rad_s = 0.5;
  x(px::cmd + 1) = 1.0;
  pp::actuator_derivatives(cfg, u, x, dx);
  EXPECT_EQ(dx(px::motor + 1), 0.5);
  // Under the limit, the rate-limited motor is the filtered command: no lag of its own.
  x(px::motor + 1) = x(px::cmd + 1) = u(1) - 0.001;
  pp::actuator_derivatives(cfg, u, x, dx);
  ASSERT_LT(std::abs(dx(px::cmd + 1)), 0.5);
  EXPECT_EQ(dx(px::motor + 1), dx(px::cmd + 1));
}

TEST(PlantParts, ThrottleDerivativesOfEq4AndSpoolDown) {
  const PlantConfig cfg = bare_config();
  VecX x = VecX::Zero(px::n), dx = VecX::Zero(px::n);
  x(px::throttle) = 0.6;
  x(px::throttle_rate) = 0.2;
  x(px::cmd + 3) = 0.4;
  const double sigma = pp::throttle_derivatives(cfg, 0.3, true, x, dx);
  EXPECT_NEAR(sigma, 0.129469696188, 1e-11);
  EXPECT_EQ(dx(px::throttle), 0.2);
  EXPECT_NEAR(dx(px::throttle_rate), 20 * (0.4 - 0.129469696188) - 20 * 0.2, 1e-9);
  pp::throttle_derivatives(cfg, 0.3, false, x, dx);
  EXPECT_NEAR(dx(px::throttle), -0.6 / 0.3, 1e-15);
  EXPECT_NEAR(dx(px::throttle_rate), -0.2 / 0.3, 1e-15);
}

}  // namespace
