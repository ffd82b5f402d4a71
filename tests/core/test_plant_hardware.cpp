// The plant per contract (../shared/docs/measured-data.md) against physics the
// test computes itself: the servo reaction torque conserves J w + h_g of a
// free-floating vehicle; the quadratic drag law; engine cut, spool-down and
// idle; the laser altimeter's geometry; the leg switches' debounce; the
// landing surface after lift-off; the motor travel clamp.
#include <gtest/gtest.h>

#include <random>

#include "test_support.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/quaternion.hpp"

using namespace vtvl;
using vtvl_test::calm_scenario;
using vtvl_test::edited_vehicle;

namespace {

// The test's own rotations (active, right-handed), independent of the core's.
Mat3 Rx(double a) {
  Mat3 m;
  m << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return m;
}
Mat3 Ry(double a) {
  Mat3 m;
  m << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return m;
}
Mat3 Rz(double a) {
  Mat3 m;
  m << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return m;
}
Mat3 rotation_of(const Vec4& q) {  // body -> NED, scalar first
  const double w = q(0), x = q(1), y = q(2), z = q(3);
  Mat3 R;
  R << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y), 2 * (x * y + w * z),
      1 - 2 * (x * x + z * z), 2 * (y * z - w * x), 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return R;
}

// h_g of the contract: J_e dx' sum_k a_x,k + J_f dy' a_y + J_f dz' a_z.
Vec3 gimbal_momentum(const VehicleParams& v, const Vec3& g, const Vec3& rate, double scale) {
  const double Je = v.engine_inertia_own_yy_kgm2, Jf = gimbal_frame_inertia(v);
  Vec3 h = Jf * rate(1) * (Rz(g(2)) * Vec3::UnitY()) + Jf * rate(2) * Vec3::UnitZ();
  for (const EngineMount& e : engine_mounts(v)) {
    const Mat3 inst = Rz(e.install_euler_rad(2)) * Ry(e.install_euler_rad(1)) * Rx(e.install_euler_rad(0));
    h += Je * rate(0) * (Rz(g(2)) * Ry(g(1)) * inst * Vec3::UnitY());
  }
  return scale * h;
}

// A free-floating vehicle with its engines cut, spinning, gimbal driven
// through random large-angle moves; returns max |L(t) - L(0)| / (max |h_g| + |J w0|).
double momentum_drift(const VehicleParams& v, double scale, double* h_max_out = nullptr) {
  ScenarioParams s = calm_scenario();
  s.initial_state.position_ned_m = Vec3(0, 0, -50);
  s.initial_state.omega_body_rad_s = Vec3(0.4, -0.25, 0.3);
  s.initial_state.throttle_hover_trim = false;
  s.initial_state.throttle_state = 0.0;  // no thrust, no fuel flow: fixed mass properties
  PlantConfig c = make_plant_config(v, "ideal");
  c.servo_reaction_torque = true;
  c.servo_reaction_inertia_scale = scale;
  c.gravity = false;
  c.ground = false;
  c.flat_earth = true;  // site NED inertial (no Earth rate)
  c.earth_rotation = false;
  c.wind = false;
  c.sensor_noise = false;
  c.cda_body_m2.setZero();
  c.rtol = 1e-12;
  c.atol = 1e-12;
  Plant p(v, s, c, 3);
  const Mat3 J = p.mass_properties().inertia_kgm2;
  auto L = [&]() {
    const VecX& x = p.state();
    const Vec3 w = x.segment<3>(px::omega_i);
    const Vec3 h = gimbal_momentum(v, x.segment<3>(px::gimbal), x.segment<3>(px::gimbal_rate), scale);
    return Vec3(rotation_of(x.segment<4>(px::q).normalized()) * (J * w + h));
  };
  const Vec3 L0 = L();
  const double Jw0 = (J * s.initial_state.omega_body_rad_s).norm();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<SensorSample> out;
  double drift = 0, h_max = 0;
  PlantCommand cmd{Input::Zero(), false};
  for (int k = 0; k < 40; ++k) {  // a new random target every 0.1 s: 4 s of large moves
    for (int i = 0; i < 3; ++i) cmd.u(i) = 0.95 * v.command_limits_rad(i) * U(rng);
    const double t_end = 0.1 * (k + 1);
    while (p.time_s() < t_end - 1e-12) {
      p.step(std::min(t_end, p.time_s() + 0.01), cmd, out);
      const VecX& x = p.state();
      h_max = std::max(h_max, gimbal_momentum(v, x.segment<3>(px::gimbal), x.segment<3>(px::gimbal_rate), scale).norm());
      drift = std::max(drift, (L() - L0).norm());
    }
  }
  EXPECT_NEAR(p.state()(px::fuel), v.fuel_initial_kg, 0.0);  // engines off: no fuel burnt
  if (h_max_out) *h_max_out = h_max;
  return drift / (h_max + Jw0);
}

}  // namespace

TEST(PlantReactionTorque, FreeFloatingVehicleConservesTotalAngularMomentum) {
  // Large angles: +-40 deg on every gimbal axis (the motor travel with them).
  const VehicleParams v = edited_vehicle([](auto& j) {
    j["gimbal"]["command_limits_deg"] = {40.0, 40.0, 40.0};
    j["gimbal"]["motor"]["travel_limits_deg"] = {42.0, 42.0, 42.0};
  });
  double h_max = 0;
  EXPECT_LT(momentum_drift(v, 1.0, &h_max), 1e-9);
  EXPECT_GT(h_max, 1e-3);  // the gimbal really moved: |h_g| comparable with |J w0| ~ 0.1
}

TEST(PlantReactionTorque, ConservedWithAnAsymmetricTrimRingAndAScale) {
  // Two engines 90 deg apart: their trim axes do not cancel, so the trim
  // servo's momentum and its products with the pitch and yaw rates count.
  const VehicleParams v = edited_vehicle([](auto& j) {
    j["gimbal"]["command_limits_deg"] = {30.0, 35.0, 35.0};
    j["gimbal"]["motor"]["travel_limits_deg"] = {32.0, 37.0, 37.0};
    j["engines"]["mounts"][1]["position_body_m"] = {0.01, -0.088388, 0.088388};
    j["engines"]["mounts"][1]["install_euler_rad"] = {2.3561945, 0.0, 0.0};
    j["engines"]["inertia_own_yy_kgm2"] = 0.01;  // a heavy engine: the trim term well above the tolerance
    for (const char* k : {"dry_kg", "cg_dry_body_m", "inertia_dry_kgm2", "dry_includes_engines"}) j["mass"].erase(k);
  });
  EXPECT_LT(momentum_drift(v, 1.7, nullptr), 1e-9);
}

TEST(PlantReactionTorque, WithoutTheTorqueTheBodyMomentumAloneIsConserved) {
  // The check has teeth: the reaction switched off, J w alone is constant and
  // J w + h_g is not (it changes by h_g).
  const VehicleParams v = edited_vehicle([](auto& j) {
    j["gimbal"]["command_limits_deg"] = {40.0, 40.0, 40.0};
    j["gimbal"]["motor"]["travel_limits_deg"] = {42.0, 42.0, 42.0};
  });
  ScenarioParams s = calm_scenario();
  s.initial_state.omega_body_rad_s = Vec3(0.4, -0.25, 0.3);
  s.initial_state.throttle_hover_trim = false;
  s.initial_state.throttle_state = 0.0;
  PlantConfig c = make_plant_config(v, "ideal");
  EXPECT_FALSE(c.servo_reaction_torque);  // ideal plant: none (paper-notes.md)
  EXPECT_TRUE(make_plant_config(v, "mismatch").servo_reaction_torque);
  c.gravity = c.ground = c.wind = c.sensor_noise = c.earth_rotation = false;
  c.flat_earth = true;
  c.rtol = c.atol = 1e-12;
  Plant p(v, s, c, 3);
  const Mat3 J = p.mass_properties().inertia_kgm2;
  const Vec3 L0 = rotation_of(s.initial_state.quaternion_body_to_ned) * (J * s.initial_state.omega_body_rad_s);
  std::vector<SensorSample> out;
  p.step(1.0, PlantCommand{Input(Vec4(0.3, 0.5, -0.5, 0)), false}, out);
  const VecX& x = p.state();
  const Vec3 Lb = rotation_of(x.segment<4>(px::q).normalized()) * (J * Vec3(x.segment<3>(px::omega_i)));
  EXPECT_LT((Lb - L0).norm(), 1e-9 * L0.norm());
}

TEST(PlantReactionTorque, EffectInVehicleFileSwitchesItOnWithItsScale) {
  const VehicleParams v = edited_vehicle([](auto& j) { j["effects"]["servo_reaction_torque"] = {{"inertia_scale", 0.8}}; });
  const PlantConfig c = make_plant_config(v, "ideal");
  EXPECT_TRUE(c.servo_reaction_torque);
  EXPECT_DOUBLE_EQ(c.servo_reaction_inertia_scale, 0.8);
  auto negative = [] { edited_vehicle([](auto& j) { j["effects"]["servo_reaction_torque"]["inertia_scale"] = -1; }); };
  EXPECT_THROW(negative(), InputError);
}

TEST(PlantDrag, QuadraticLawWithTheNormOfTheAirRelativeVelocity) {
  // Engines cut, no gravity, calm air, a velocity off every axis: the
  // specific force is the drag alone, -1/2 rho CdA_i |v| v_i / m.
  const VehicleParams v = vtvl_test::paper_vehicle();
  ScenarioParams s = calm_scenario();
  s.initial_state.position_ned_m = Vec3(0, 0, -20);
  s.initial_state.velocity_ned_m_s = Vec3(3.0, -4.0, 5.0);
  s.initial_state.throttle_hover_trim = false;
  s.initial_state.throttle_state = 0.0;
  PlantConfig c = make_plant_config(v, "ideal");
  c.gravity = c.ground = c.wind = c.sensor_noise = c.earth_rotation = false;
  c.flat_earth = true;
  Plant p(v, s, c, 1);
  const PlantTruth t = p.truth();
  const Vec3 vb = rotation_of(t.q_body_to_ned).transpose() * t.velocity_ned_m_s;
  // ISA troposphere density at the site's altitude (the standard's formula).
  const double h = v.site.altitude_m, T = 288.15 - 0.0065 * h;
  const double rho = 1.225 * std::pow(T / 288.15, 9.80665 / (287.05287 * 0.0065) - 1);
  const Vec3 expect = -0.5 * rho * vb.norm() * v.cda_body_m2.cwiseProduct(vb) / p.mass_properties().mass_kg;
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(t.specific_force_body_m_s2(i), expect(i), 1e-6 * expect.norm());
  // Not the per-axis law v_i |v_i|.
  Vec3 per_axis;
  for (int i = 0; i < 3; ++i) per_axis(i) = -0.5 * rho * v.cda_body_m2(i) * vb(i) * std::abs(vb(i)) / p.mass_properties().mass_kg;
  EXPECT_GT((per_axis - expect).norm(), 0.1 * expect.norm());
}

TEST(PlantEngine, CutStopsTheFuelAndTheThrustSpoolsDown) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  ScenarioParams s = calm_scenario();
  s.initial_state.position_ned_m = Vec3(0, 0, -100);
  PlantConfig c = make_plant_config(v, "ideal");
  c.ground = c.sensor_noise = false;
  c.rtol = c.atol = 1e-11;
  Plant p(v, s, c, 1);
  std::vector<SensorSample> out;
  const double xi0 = p.state()(px::throttle);
  const double fuel0 = p.state()(px::fuel);
  p.step(2.0, PlantCommand{Input::Zero(), false}, out);
  EXPECT_EQ(p.state()(px::fuel), fuel0);  // no fuel flows with the engines off
  EXPECT_FALSE(p.truth().engine_on);
  // xi(t) = xi0 exp(-t / tau); thrust from eqs. 5-6.
  const double xi = xi0 * std::exp(-2.0 / v.spool_down_time_constant_s);
  const double sigma = (std::exp(v.throttle_ke * xi) - 1) / (std::exp(v.throttle_ke) - 1);
  EXPECT_NEAR(p.truth().thrust_total_N, 2 * v.thrust_max_each_N * sigma, 1e-6);
  EXPECT_LT(p.truth().thrust_total_N, 0.2 * 45.0);
}

TEST(PlantEngine, ARunningEngineSettlesAtIdleForAZeroCommand) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  ScenarioParams s = calm_scenario();
  s.initial_state.position_ned_m = Vec3(0, 0, -100);
  PlantConfig c = make_plant_config(v, "ideal");
  c.ground = c.sensor_noise = false;
  Plant p(v, s, c, 1);
  std::vector<SensorSample> out;
  p.step(20.0, PlantCommand{Input::Zero(), true}, out);
  // Eqs. 4-5 settle slowly near idle (d sigma / d xi is small there): within 1 % after 20 s.
  EXPECT_NEAR(p.truth().thrust_total_N, 2 * v.thrust_max_each_N * v.idle_throttle, 0.01 * 2 * v.thrust_max_each_N * v.idle_throttle);
}

namespace {
// A vehicle rising at 1 m/s without gravity or thrust from a pad with a
// landing surface 2.5 m below it (in force once the feet are clear), tilted
// by `tilt` about its own z axis; the altimeter checked against the test's
// own geometry at every sample.
int check_altimeter(const VehicleParams& v, double tilt, double t_end, int* invalid) {
  ScenarioParams s = calm_scenario();
  const Vec4 q0 = s.initial_state.quaternion_body_to_ned;
  s.initial_state.quaternion_body_to_ned = quat_multiply<double>(q0, Vec4(std::cos(tilt / 2), 0, 0, std::sin(tilt / 2)));
  s.initial_state.velocity_ned_m_s = Vec3(0, 0, -1.0);
  s.initial_state.throttle_hover_trim = false;
  s.initial_state.throttle_state = 0.0;
  PlantConfig c = make_plant_config(v, "ideal");
  c.gravity = c.sensor_noise = c.wind = c.earth_rotation = false;
  c.flat_earth = true;
  c.landing_surface_height_m = -2.5;
  Plant p(v, s, c, 1);
  std::vector<SensorSample> out;
  int n = 0;
  *invalid = 0;
  while (p.time_s() < t_end - 1e-9) {
    out.clear();
    p.step(p.time_s() + 0.02, PlantCommand{Input::Zero(), false}, out);
    const PlantTruth t = p.truth();
    for (const SensorSample& a : out) {
      if (a.kind != SensorKind::altimeter) continue;
      EXPECT_NEAR(a.t_s, t.t_s, 1e-12);
      const Mat3 R = rotation_of(t.q_body_to_ned);
      const Vec3 mount = t.position_ned_m + R * (v.sensors.altimeter_position_body_m - p.mass_properties().cg_body_m);
      const double range = (p.ground_down_m() - mount(2)) / (-R.col(0))(2);
      const bool in_range = range >= v.sensors.altimeter_range_min_m && range <= v.sensors.altimeter_range_max_m;
      EXPECT_EQ(a.v[1], in_range ? 1.0 : 0.0) << "t = " << t.t_s;
      if (in_range) {
        EXPECT_NEAR(a.v[0], range - v.sensors.altimeter_position_body_m(0), 1e-9);  // feet at body x = 0
      } else {
        ++*invalid;
      }
      ++n;
    }
  }
  return n;
}
}  // namespace

TEST(PlantSensors, AltimeterReadsTheFeetPlaneHeightAndItsSlantRange) {
  int invalid = 0;
  EXPECT_EQ(check_altimeter(vtvl_test::paper_vehicle(), deg2rad(10), 1.0, &invalid), 50);  // 50 Hz over 1 s
  EXPECT_EQ(invalid, 0);
}

TEST(PlantSensors, AltimeterOutOfRangeIsFlaggedInvalid) {
  const VehicleParams v = edited_vehicle([](auto& j) { j["sensors"]["altimeter"]["range_max_m"] = 2.0; });
  int invalid = 0;
  check_altimeter(v, 0.0, 1.0, &invalid);
  EXPECT_GT(invalid, 20);  // the landing surface 2.5 m down is beyond 2 m from the start on
}

TEST(PlantSensors, LegSwitchesOpenAfterLiftOffWithTheirDebounce) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  const ScenarioParams s = calm_scenario();
  PlantConfig c = make_plant_config(v, "ideal");
  c.sensor_noise = false;
  Plant p(v, s, c, 1);
  std::vector<SensorSample> out;
  // On the pad at idle: the feet carry the weight, every switch closed.
  Input u = Input::Zero();
  u(3) = 0.0;
  for (int k = 0; k < 200; ++k) p.step(0.01 * (k + 1), PlantCommand{u, true}, out);
  int last_mask = -1;
  for (const SensorSample& a : out)
    if (a.kind == SensorKind::leg_contact) last_mask = static_cast<int>(a.v[1]);
  EXPECT_EQ(last_mask, 0xF);
  EXPECT_GT(p.truth().foot_load_N, 0.5 * p.mass_properties().mass_kg * 9.8);
  // Full throttle: lift-off. Find when the true load fell below the threshold
  // on every foot and when the switches said so.
  out.clear();
  u(3) = 1.0;
  double t_unloaded = -1, t_open = -1;
  while (p.time_s() < 4.0 - 1e-9) {
    p.step(p.time_s() + 0.005, PlantCommand{u, true}, out);
    const PlantTruth t = p.truth();
    bool all_below = true;
    for (int k = 0; k < 4; ++k) all_below = all_below && t.foot_normal_N[k] <= v.sensors.leg_switch_force_threshold_N;
    if (t_unloaded < 0 && all_below) t_unloaded = t.t_s;
  }
  for (const SensorSample& a : out)
    if (a.kind == SensorKind::leg_contact && t_open < 0 && a.v[0] == 0.0) t_open = a.t_s;
  ASSERT_GT(t_unloaded, 0);
  ASSERT_GT(t_open, 0);
  EXPECT_GE(t_open - t_unloaded, v.sensors.leg_switch_debounce_s - 0.006);  // one sample of slack
  EXPECT_LE(t_open - t_unloaded, v.sensors.leg_switch_debounce_s + 0.011);
  EXPECT_TRUE(p.landing_surface_active());
}

TEST(PlantGround, LandingSurfaceHeightIsInForceAfterLiftOff) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  const ScenarioParams s = calm_scenario();
  PlantConfig c = make_plant_config(v, "ideal");
  c.sensor_noise = false;
  c.landing_surface_height_m = 0.04;
  Plant p(v, s, c, 1);
  const double pad = p.ground_down_m();
  std::vector<SensorSample> out;
  Input u = Input::Zero();
  u(3) = 1.0;
  while (!p.landing_surface_active() && p.time_s() < 5) p.step(p.time_s() + 0.01, PlantCommand{u, true}, out);
  ASSERT_TRUE(p.landing_surface_active());
  EXPECT_NEAR(p.ground_down_m(), pad - 0.04, 1e-12);
  // The truth's height is now above the landing surface: 4 cm less than above the pad.
  const PlantTruth t = p.truth();
  EXPECT_GT(t.height_m, 0.0);
  EXPECT_GT(-t.position_ned_m(2), 0.04);
}

TEST(PlantActuators, MotorTravelClampsTheGimbalInput) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  ScenarioParams s = calm_scenario();
  s.initial_state.position_ned_m = Vec3(0, 0, -50);
  PlantConfig c = make_plant_config(v, "ideal");
  c.gravity = c.ground = c.sensor_noise = false;
  c.flat_earth = true;
  Input u = Input::Zero();
  u(1) = deg2rad(40);  // beyond the travel (17 deg)
  std::vector<SensorSample> out;
  // The ideal plant (the comparison model) has no motor: the logged command as it is.
  Plant free_plant(v, s, c, 1);
  free_plant.step(2.0, PlantCommand{u, false}, out);
  EXPECT_NEAR(free_plant.truth().gimbal_rad(1), deg2rad(40), 1e-6);
  // With the motor (mismatch sets it) the travel clamps.
  EXPECT_TRUE(make_plant_config(v, "mismatch").motor_travel_limit);
  c.motor_travel_limit = true;
  Plant p(v, s, c, 1);
  p.step(2.0, PlantCommand{u, false}, out);
  EXPECT_NEAR(p.truth().gimbal_rad(1), v.motor_travel_limits_rad(1), 1e-6);
  EXPECT_GT(v.motor_travel_limits_rad(1), v.command_limits_rad(1));
}

// Plant::sensors_at (the noise-free sensor models the vectorised bindings
// evaluate over a log) against the plant's own samples, noise off: the IMU,
// encoder and load cell at each 200 Hz sample, the altimeter at each 50 Hz
// one, over a take-off with gimbal moves (mismatch plant: backlash,
// compliance, servo reaction). The only difference allowed is the plant's
// mass frozen over each 5 ms tick against x's own fuel.
TEST(PlantSensors, SensorsAtAStateAreTheSamplesOfThatState) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  const ScenarioParams s = calm_scenario();
  PlantConfig c = make_plant_config(v, "mismatch");
  c.sensor_noise = false;
  c.gyro_bias_rad_s = Vec3(1e-3, -2e-3, 5e-4);
  Plant p(v, s, c, 3);
  std::vector<SensorSample> out;
  int imu = 0, alt = 0;
  for (int k = 0; k < 400; ++k) {
    Input u = Input::Zero();
    u(1) = deg2rad(4.0) * std::sin(0.02 * k);
    u(2) = deg2rad(3.0) * std::cos(0.03 * k);
    u(3) = 0.95;
    out.clear();
    p.step(0.005 * (k + 1), PlantCommand{u, true}, out);
    const PlantSensorReadings r = p.sensors_at(p.state(), p.truth().wind_ned_m_s, true);
    for (const SensorSample& a : out) {
      if (std::abs(a.t_s - p.time_s()) > 1e-12) continue;
      if (a.kind == SensorKind::imu) {
        ++imu;
        for (int i = 0; i < 3; ++i) {
          EXPECT_NEAR(a.v[i], r.gyro_rad_s(i), 1e-12) << k;
          EXPECT_NEAR(a.v[3 + i], r.accel_m_s2(i), 1e-4) << k;
        }
      } else if (a.kind == SensorKind::encoder) {
        for (int i = 0; i < 3; ++i) EXPECT_EQ(a.v[i], r.encoder_rad(i));
      } else if (a.kind == SensorKind::load_cell) {
        EXPECT_NEAR(a.v[0], r.load_cell_N, 1e-9);
      } else if (a.kind == SensorKind::altimeter) {
        ++alt;
        EXPECT_NEAR(a.v[0], r.altimeter_m, 1e-6) << k;
        EXPECT_EQ(static_cast<int>(a.v[1]), r.altimeter_flag) << k;
      }
    }
  }
  EXPECT_GE(imu, 390);
  EXPECT_GE(alt, 95);
  EXPECT_GT(p.truth().position_ned_m(2), -5.0);
  EXPECT_LT(p.truth().position_ned_m(2), -0.05);  // it flew: the altimeter left its minimum range
}
