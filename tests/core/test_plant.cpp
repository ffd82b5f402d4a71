// The high-fidelity plant against analytic physics: the Coriolis deflection of
// a dropped mass, ECEF vs flat-Earth hover within a bound derived from the
// Earth-rate terms, the backlash loop, the mount flex, the rate limit, seeds.
#include <gtest/gtest.h>

#include "test_support.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/quaternion.hpp"

using namespace vtvl;
using vtvl_test::edited_vehicle;
using vtvl_test::calm_scenario;
using vtvl_test::paper_file;
using vtvl_test::paper_vehicle;

namespace {

Input trim_input(const Plant& p) {
  Input u = Input::Zero();
  const MassProperties mp = p.mass_properties();
  const double g = gravity_ecef(p.frame().origin_ecef_m).norm();
  u(3) = mp.mass_kg * g / (2 * 26.0);
  return u;
}

std::vector<SensorSample> run(Plant& p, double t_end, const Input& u, double dt = 0.1) {
  std::vector<SensorSample> out;
  while (p.time_s() < t_end - 1e-12) p.step(std::min(t_end, p.time_s() + dt), u, out);
  return out;
}

}  // namespace

TEST(Plant, DroppedMassLandsEastByTheCoriolisDeflection) {
  const VehicleParams v = edited_vehicle([](auto& j) { j["aero"]["cda_body_m2"] = {0.0, 0.0, 0.0}; });
  ScenarioParams s = calm_scenario();
  const double h = 100.0;
  s.initial_state.position_ned_m = Vec3(0, 0, -h);
  s.initial_state.throttle_hover_trim = false;
  s.initial_state.throttle_state = 0.0;  // no thrust: a falling mass
  PlantConfig c = make_plant_config(v, "ideal");
  c.sensor_noise = false;
  c.ground = false;
  c.rtol = 1e-10;
  c.atol = 1e-10;
  Plant p(v, s, c, 1);
  const double g = gravity_ecef(p.frame().origin_ecef_m).norm();
  const double t_fall = std::sqrt(2 * h / g);
  std::vector<SensorSample> samples;
  while (p.time_s() < t_fall - 1e-12)  // engines cut: no idle thrust
    p.step(std::min(t_fall, p.time_s() + t_fall / 50), PlantCommand{Input::Zero(), false}, samples);
  const PlantTruth tr = p.truth();
  // Analytic (first order in Omega): east = (1/3) Omega g t^3 cos(latitude).
  const double east = wgs84::kEarthRate_rad_s * g * std::pow(t_fall, 3) * std::cos(v.site.latitude_rad) / 3.0;
  EXPECT_NEAR(tr.position_ned_m(2), 0.0, 0.05);  // it did fall the 100 m
  EXPECT_GT(tr.position_ned_m(1), 0.0);          // east, not west
  EXPECT_NEAR(tr.position_ned_m(1), east, 0.05 * east);
}

TEST(Plant, EcefHoverAgreesWithFlatEarthWithinEarthRateBound) {
  // Drag-free: with the quadratic law a lateral drift during the climb gives
  // a drag moment about the CG (centre of pressure below it) that the bound
  // below does not cover; the test is about the Earth-rate terms.
  const VehicleParams v = edited_vehicle([](auto& j) { j["aero"]["cda_body_m2"] = {0.0, 0.0, 0.0}; });
  const ScenarioParams s = calm_scenario();
  PlantConfig ce = make_plant_config(v, "ideal");
  ce.sensor_noise = false;
  ce.rtol = 1e-9;
  ce.atol = 1e-10;
  PlantConfig cf = ce;
  cf.flat_earth = true;  // gravity = |gravity_ecef| at the site, no Earth rate
  Plant pe(v, s, ce, 3), pf(v, s, cf, 3);
  const Input u = trim_input(pf);
  const Vec3 g_site = gravity_ecef(pf.frame().origin_ecef_m);
  const double g = g_site.norm();
  const double R_earth = wgs84::kSemiMajorAxis_m;
  // The J2 plumb line deviates from the ellipsoid normal (the flat run's down) by a small angle.
  const Vec3 down_ecef = pf.frame().R_ned_to_ecef.col(2);
  const double deflection = std::acos(std::min(1.0, g_site.normalized().dot(down_ecef)));
  // Bound on |p_ecef - p_flat|: the acceleration difference is at most the
  // Coriolis term 2 Omega |v| plus the vertical gravity gradient 2 g h / R
  // (and its horizontal tilt g |p_h| / R) and the plumb line's deflection
  // from the ellipsoid normal g * angle; integrate it twice along the flat
  // run, and allow a factor 2 for the coupling through attitude.
  double bound = 0, dv = 0;
  std::vector<SensorSample> tmp;
  const double dt = 0.05;
  double max_sep = 0;
  while (pf.time_s() < 60.0 - 1e-9) {
    const double t1 = pf.time_s() + dt;
    pf.step(t1, u, tmp);
    pe.step(t1, u, tmp);
    const PlantTruth a = pf.truth(), b = pe.truth();
    const double acc = 2 * wgs84::kEarthRate_rad_s * a.velocity_ned_m_s.norm() + g * deflection +
                       2 * g * std::abs(a.position_ned_m(2)) / R_earth + g * a.position_ned_m.head<2>().norm() / R_earth;
    dv += acc * dt;
    bound += dv * dt;
    max_sep = std::max(max_sep, (a.position_ned_m - b.position_ned_m).norm() / (2 * bound + 1e-6));
  }
  const PlantTruth a = pf.truth(), b = pe.truth();
  EXPECT_GT(-a.position_ned_m(2), 10.0);  // the fuel burn made it climb: a non-trivial run
  EXPECT_LE(max_sep, 1.0) << "separation exceeded the derived bound";
  EXPECT_GT((a.position_ned_m - b.position_ned_m).norm(), 0.0);  // and the Earth's rotation is really there
}

TEST(Plant, BacklashTriangleGivesLoopOfTwiceTheHalfWidth) {
  const VehicleParams v = paper_vehicle();
  ScenarioParams s = calm_scenario();
  PlantConfig c = make_plant_config(v, "mismatch");
  c.sensor_noise = false;
  c.compliance = false;
  Plant p(v, s, c, 5);
  const double amp = deg2rad(10), period = 80.0, rate = 4 * amp / period;  // amp/2 > 2 hw: the play is crossed
  Input u = trim_input(p);
  // The gimbal (pitch) against the command on the rising and falling sweeps.
  double up = 0, down = 0;
  std::vector<SensorSample> out;
  for (int k = 1; k <= static_cast<int>(period / 0.05) + 1; ++k) {
    const double t = k * 0.05;
    const double ph = std::fmod(t, period) / period;
    const double cmd = ph < 0.25 ? 4 * amp * ph : ph < 0.75 ? amp * (2 - 4 * ph) : amp * (4 * ph - 4);
    u(1) = cmd;
    p.step(t, u, out);
    const double g = p.truth().gimbal_rad(1);
    // The same command (+amp/2) on the rising and on the falling sweep.
    if (std::abs(ph - 0.125) < 1e-9) up = cmd - g;
    if (std::abs(ph - 0.375) < 1e-9) down = cmd - g;
  }
  const double hw = v.backlash_half_width_rad(1);
  // Tracking lags of the filter, motor and servo add 2 rate (tau_f + tau_m + 2 zeta/wn) to the width.
  const double wn = 2 * kPi * v.servo[1].natural_freq_hz;
  const double lag = rate * (1 / (2 * kPi * 100.0) + v.motor_time_constant_s + 2 * v.servo[1].damping_ratio / wn);
  const double width = up - down;
  EXPECT_NEAR(width, 2 * hw + 2 * lag, 0.02 * (2 * hw));
  EXPECT_GT(width, 1.9 * hw);
}

TEST(Plant, MountComplianceHasConfiguredFrequencyAndDamping) {
  const VehicleParams v = edited_vehicle([](auto& j) {
    j["effects"] = {{"mount_compliance", {{"natural_freq_hz", 12.0}, {"damping_ratio", 0.15}}},
                    {"servo_dynamics", {{"natural_freq_hz", 300.0}, {"damping_ratio", 1.0}}}};
  });
  ScenarioParams s = calm_scenario();
  PlantConfig c = make_plant_config(v, "ideal");
  ASSERT_TRUE(c.compliance);
  c.sensor_noise = false;
  c.rtol = 1e-9;
  c.atol = 1e-11;
  Plant p(v, s, c, 2);
  Input u = trim_input(p);
  u(1) = deg2rad(2);
  std::vector<SensorSample> out;
  std::vector<double> t, e;
  for (int k = 1; k <= 800; ++k) {
    p.step(k * 0.0005, u, out);
    t.push_back(p.time_s());
    e.push_back(p.truth().thrust_axis_rad(1) - deg2rad(2));
  }
  // Successive maxima of the error after the transient of the fast servo.
  std::vector<std::pair<double, double>> peaks;
  for (size_t i = 1; i + 1 < e.size(); ++i)
    if (t[i] > 0.02 && e[i] > e[i - 1] && e[i] >= e[i + 1] && e[i] > 0) peaks.emplace_back(t[i], e[i]);
  ASSERT_GE(peaks.size(), 3u);
  const double Td = peaks[2].first - peaks[1].first;
  const double delta = std::log(peaks[1].second / peaks[2].second);
  const double zeta = delta / std::sqrt(4 * kPi * kPi + delta * delta);
  const double wn = 2 * kPi / Td / std::sqrt(1 - zeta * zeta);
  EXPECT_NEAR(zeta, 0.15, 0.03 * 0.15);
  EXPECT_NEAR(wn, 2 * kPi * 12.0, 0.03 * 2 * kPi * 12.0);
}

TEST(Plant, MotorRateLimitHolds) {
  const VehicleParams v = paper_vehicle();
  PlantConfig c = make_plant_config(v, "mismatch");
  c.sensor_noise = false;
  Plant p(v, calm_scenario(), c, 4);
  Input u = trim_input(p);
  u(2) = deg2rad(15);  // a large yaw step
  std::vector<SensorSample> out;
  double prev = p.state()(px::motor + 2), max_rate = 0;
  for (int k = 1; k <= 200; ++k) {
    p.step(k * 0.001, u, out);
    const double m = p.state()(px::motor + 2);
    max_rate = std::max(max_rate, std::abs(m - prev) / 0.001);
    prev = m;
  }
  EXPECT_LE(max_rate, v.motor_rate_limit_rad_s * (1 + 1e-6));
  EXPECT_GT(max_rate, 0.95 * v.motor_rate_limit_rad_s);  // and it is reached
}

TEST(Plant, SameSeedSameBitsDifferentSeedsDiffer) {
  const VehicleParams v = paper_vehicle();
  const ScenarioParams s = load_scenario_file(paper_file("scenario.json"));  // wind on
  const PlantConfig c = make_plant_config(v, "mismatch");
  auto sample = [&](std::uint64_t seed) {
    Plant p(v, s, c, seed);
    Input u = trim_input(p);
    u(3) += 0.05;
    u(1) = deg2rad(1);
    auto out = run(p, 3.0, u);
    std::vector<double> flat;
    for (const auto& x : out)
      for (double d : x.v) flat.push_back(d);
    for (int i = 0; i < p.state().size(); ++i) flat.push_back(p.state()(i));
    return flat;
  };
  const auto a = sample(11), b = sample(11), c2 = sample(12);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(double)));
  ASSERT_EQ(a.size(), c2.size());
  EXPECT_NE(0, std::memcmp(a.data(), c2.data(), a.size() * sizeof(double)));
}

TEST(Plant, SensorsSampleAtTheirRates) {
  const VehicleParams v = paper_vehicle();
  Plant p(v, calm_scenario(), make_plant_config(v, "ideal"), 9);
  const auto out = run(p, 1.0, trim_input(p));
  int n[kSensorKinds] = {};
  for (const auto& s : out) {
    ASSERT_GE(static_cast<int>(s.kind), 0);
    ASSERT_LT(static_cast<int>(s.kind), kSensorKinds);
    ++n[static_cast<int>(s.kind)];
  }
  EXPECT_EQ(n[static_cast<int>(SensorKind::imu)], 200);
  EXPECT_EQ(n[static_cast<int>(SensorKind::attitude)], 50);
  EXPECT_EQ(n[static_cast<int>(SensorKind::position)], 10);
  EXPECT_EQ(n[static_cast<int>(SensorKind::altimeter)], 50);
  EXPECT_EQ(n[static_cast<int>(SensorKind::leg_contact)], 200);
  // Accelerometer in hover reads the specific force: about +g along body x.
  double ax = 0;
  int k = 0;
  for (const auto& s : out)
    if (s.kind == SensorKind::imu) {
      ax += s.v[3];
      ++k;
    }
  EXPECT_NEAR(ax / k, gravity_ecef(p.frame().origin_ecef_m).norm(), 0.02);
}
