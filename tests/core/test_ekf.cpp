// The EKF against the high-fidelity plant: NEES consistency over seeded Monte
// Carlo runs (chi-square band), the actuator estimate under backlash and
// mount compliance, unit quaternion / SPD covariance / no NaN with gating of
// absurd samples, and the Earth-rate compensation of the gyro.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <random>

#include "test_support.hpp"
#include "vtvl/ekf.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/quaternion.hpp"

using namespace vtvl;
using vtvl_test::calm_scenario;
using vtvl_test::paper_file;
using vtvl_test::paper_vehicle;

namespace {

double hover_ratio(const Plant& p) {
  const double g = gravity_ecef(p.frame().origin_ecef_m).norm();
  return p.mass_properties().mass_kg * g / (2 * p.config().thrust_scale * 26.0);
}

// The 21-state of the plant's truth.
State truth_state(const PlantTruth& tr, bool thrust_axis) {
  State x = State::Zero();
  x.segment<4>(ix::q) = tr.q_body_to_ned;
  x.segment<3>(ix::omega) = tr.omega_body_rad_s;
  x.segment<3>(ix::pos) = tr.position_ned_m;
  x.segment<3>(ix::vel) = tr.velocity_ned_m_s;
  x.segment<3>(ix::gimbal) = thrust_axis ? tr.thrust_axis_rad : tr.gimbal_rad;
  x.segment<3>(ix::gimbal_rate) = tr.gimbal_rate_rad_s;
  x(ix::throttle) = tr.throttle_state;
  x(ix::throttle_rate) = tr.throttle_state_rate;
  return x;
}

// Attitude error as the EKF defines it: q_true = q_hat o exp(e).
Vec3 attitude_error(const Vec4& q_hat, const Vec4& q_true) {
  Vec4 d = quat_multiply<double>(Vec4(q_hat(0), -q_hat(1), -q_hat(2), -q_hat(3)), q_true);
  if (d(0) < 0) d = -d;
  const double s = d.tail<3>().norm();
  return s < 1e-12 ? Vec3(2.0 * d.tail<3>()) : Vec3(2.0 * std::atan2(s, d(0)) / s * d.tail<3>());
}

// Open-loop schedule near hover: lift off, gimbal doublets (pitch, yaw, trim).
Input hover_schedule(double t, double trim) {
  Input u = Input::Zero();
  u(3) = trim * (t >= 0.5 && t < 2.0 ? 1.05 : (t >= 4.0 && t < 5.0 ? 0.97 : 1.0));
  auto doublet = [](double t, double t0, double a) { return t >= t0 && t < t0 + 0.3 ? a : (t >= t0 + 0.3 && t < t0 + 0.6 ? -a : 0.0); };
  u(1) = doublet(t, 2.5, deg2rad(0.4));
  u(2) = doublet(t, 3.5, deg2rad(0.4));
  u(0) = doublet(t, 4.5, deg2rad(0.5));
  return u;
}

bool positive_definite(const EkfCovariance& P) {
  if (!P.allFinite() || (P - P.transpose()).cwiseAbs().maxCoeff() > 1e-12 * (1 + P.cwiseAbs().maxCoeff())) return false;
  return Eigen::LLT<EkfCovariance>(P).info() == Eigen::Success;
}

// Chi-square quantile (Wilson-Hilferty) with k dof at the normal quantile z.
double chi2_wh(double k, double z) {
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
}

EkfSettings settings_for(bool mismatch) {
  EkfConfig c = load_controller_file(paper_file("controller.json")).ekf;
  if (!mismatch) c.process_model_includes.clear();  // the ideal plant has neither effect
  return ekf_settings(c);
}

}  // namespace

TEST(Ekf, SettingsFromControllerFileAndValidation) {
  const EkfSettings s = settings_for(true);
  EXPECT_TRUE(s.model_backlash);
  EXPECT_TRUE(s.model_compliance);
  EXPECT_TRUE(s.use_encoders);
  EXPECT_DOUBLE_EQ(s.rate_hz, 10.0);
  EXPECT_FALSE(settings_for(false).model_backlash);
  EkfSettings b = s;
  b.backlash_smoothing_rad = 0;
  EXPECT_THROW(b.validate(), InputError);
  b = s;
  b.actuator_substeps = 0;
  EXPECT_THROW(b.validate(), InputError);
}

// (1) Consistency: averaged NEES of (attitude, position, velocity) over 25
// seeded runs of 6 s of near-hover open-loop flight on the ideal plant
// without wind lies in its 95 % band at (nearly) every update.
TEST(Ekf, NeesOfNavigationErrorIsInTheChiSquareBand) {
  const VehicleParams v = paper_vehicle();
  const ScenarioParams sc = calm_scenario();
  PlantConfig cfg = make_plant_config(v, "ideal");
  cfg.wind = false;
  const EkfSettings es = settings_for(false);
  constexpr int kRuns = 25, kSteps = 60, kDim = 9;
  const double dt = 0.1;
  std::vector<double> nees_sum(kSteps, 0.0);
  double time_total_s = 0;
  long updates = 0;
  for (int run = 0; run < kRuns; ++run) {
    const std::uint64_t seed = 1000 + run;
    Plant plant(v, sc, cfg, seed);
    const double trim = hover_ratio(plant);
    Ekf ekf;
    ekf.setup(v, es);
    // Initial estimate drawn from the initial covariance around the truth.
    const EkfCovariance P0 = ekf.initial_covariance();
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n01;
    State x0 = truth_state(plant.truth(), false);
    Vec3 e_att, e_pos, e_vel, e_b;
    for (int i = 0; i < 3; ++i) {
      e_att(i) = std::sqrt(P0(ie::att + i, ie::att + i)) * n01(rng);
      e_pos(i) = std::sqrt(P0(ie::pos + i, ie::pos + i)) * n01(rng);
      e_vel(i) = std::sqrt(P0(ie::vel + i, ie::vel + i)) * n01(rng);
      e_b(i) = std::sqrt(P0(ie::gyro_bias + i, ie::gyro_bias + i)) * n01(rng);
    }
    // q_true = q_hat o exp(e)  =>  q_hat = q_true o exp(-e)
    const Vec3 r = -e_att;
    const double a = r.norm();
    const Vec4 dq = a < 1e-12 ? Vec4(1, 0, 0, 0) : Vec4(std::cos(a / 2), std::sin(a / 2) * r(0) / a, std::sin(a / 2) * r(1) / a, std::sin(a / 2) * r(2) / a);
    x0.segment<4>(ix::q) = quat_multiply<double>(Vec4(x0.segment<4>(ix::q)), dq);
    x0.segment<3>(ix::pos) -= e_pos;
    x0.segment<3>(ix::vel) -= e_vel;
    ekf.reset(0.0, x0, -e_b);  // the plant's bias starts at zero
    std::vector<SensorSample> samples;
    samples.reserve(256);
    for (int k = 0; k < kSteps; ++k) {
      const double t0 = k * dt, t1 = (k + 1) * dt;
      const Input u = hover_schedule(t0, trim);
      samples.clear();
      ASSERT_EQ(plant.step(t1, u, samples), IntegratorStatus::ok);
      const auto c0 = std::chrono::steady_clock::now();
      ASSERT_EQ(ekf.update(t1, samples, u), EkfStatus::ok);
      time_total_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
      ++updates;
      const PlantTruth tr = plant.truth();
      const State& x = ekf.state();
      Eigen::Matrix<double, kDim, 1> e;
      e << attitude_error(x.segment<4>(ix::q), tr.q_body_to_ned), tr.position_ned_m - x.segment<3>(ix::pos),
          tr.velocity_ned_m_s - x.segment<3>(ix::vel);
      const EkfCovariance P = ekf.covariance();
      ASSERT_TRUE(positive_definite(P)) << "run " << run << " step " << k;
      ASSERT_NEAR(x.segment<4>(ix::q).norm(), 1.0, 1e-12);
      ASSERT_TRUE(x.allFinite());
      const Eigen::Matrix<double, kDim, kDim> P9 = P.topLeftCorner<kDim, kDim>();
      nees_sum[k] += e.dot(P9.llt().solve(e));
    }
    EXPECT_GT(plant.contact().airborne_once, 0) << "the schedule should lift off";
    EXPECT_EQ(ekf.info().covariance_repairs, 0);
  }
  // Band of the run-averaged NEES: chi2(kDim * kRuns) / kRuns at 2.5 % and 97.5 %.
  const double lo = chi2_wh(kDim * kRuns, -1.959964) / kRuns, hi = chi2_wh(kDim * kRuns, 1.959964) / kRuns;
  int inside = 0;
  double mean = 0, worst_lo = 1e9, worst_hi = 0;
  for (int k = 0; k < kSteps; ++k) {
    const double n = nees_sum[k] / kRuns;
    mean += n / kSteps;
    worst_lo = std::min(worst_lo, n);
    worst_hi = std::max(worst_hi, n);
    if (n >= lo && n <= hi) ++inside;
  }
  std::printf("[ EKF NEES ] %d runs x %d updates: band [%.3f, %.3f], mean %.3f, min %.3f, max %.3f, inside %d / %d\n",
              kRuns, kSteps, lo, hi, mean, worst_lo, worst_hi, inside, kSteps);
  std::printf("[ EKF cost ] %.1f us per 10 Hz update (20 IMU samples, 5 attitude, 1 position, 20 encoder)\n",
              1e6 * time_total_s / static_cast<double>(updates));
  // 95 % of the updates are expected inside; allow for the correlation in time.
  EXPECT_GE(inside, 0.9 * kSteps);
  // The time-averaged NEES over all runs and updates (dof kDim per sample).
  EXPECT_GT(mean, 0.8 * kDim);
  EXPECT_LT(mean, 1.2 * kDim);
}

// (2) Mismatch plant, gimbal commands reversing through the play: the
// estimated gimbal angle (what points the thrust) tracks the true thrust axis
// better than the raw command - with encoders and without them.
TEST(Ekf, GimbalEstimateTracksThrustAxisThroughBacklashAndFlex) {
  const VehicleParams v = paper_vehicle();
  const ScenarioParams sc = calm_scenario();
  PlantConfig cfg = make_plant_config(v, "mismatch");
  cfg.wind = false;
  for (bool encoders : {true, false}) {
    Plant plant(v, sc, cfg, 7);
    const double trim = hover_ratio(plant);
    EkfSettings es = settings_for(true);
    es.use_encoders = encoders;
    Ekf ekf;
    ekf.setup(v, es);
    ekf.reset(0.0, truth_state(plant.truth(), true));
    std::vector<SensorSample> samples;
    Vec3 se_est = Vec3::Zero(), se_cmd = Vec3::Zero();
    int n = 0;
    const double dt = 0.1;
    for (int k = 0; k < 60; ++k) {
      const double t0 = k * dt;
      Input u = Input::Zero();
      u(3) = trim;
      // Square waves reversing every 0.3 / 0.4 / 0.5 s, through the whole play.
      u(0) = (static_cast<int>(t0 / 0.3 + 1e-9) % 2 ? -1 : 1) * deg2rad(1.5);
      u(1) = (static_cast<int>(t0 / 0.4 + 1e-9) % 2 ? -1 : 1) * deg2rad(3.0);
      u(2) = (static_cast<int>(t0 / 0.5 + 1e-9) % 2 ? 1 : -1) * deg2rad(3.0);
      samples.clear();
      ASSERT_EQ(plant.step(t0 + dt, u, samples), IntegratorStatus::ok);
      ASSERT_EQ(ekf.update(t0 + dt, samples, u), EkfStatus::ok);
      const PlantTruth tr = plant.truth();
      const Vec3 est = ekf.state().segment<3>(ix::gimbal);
      se_est += (est - tr.thrust_axis_rad).cwiseAbs2();
      se_cmd += (u.head<3>() - tr.thrust_axis_rad).cwiseAbs2();
      ++n;
      ASSERT_TRUE(ekf.state().allFinite());
    }
    const Vec3 rms_est = (se_est / n).cwiseSqrt(), rms_cmd = (se_cmd / n).cwiseSqrt();
    std::printf("[ EKF gimbal ] encoders %s: RMS error of the thrust axis [deg] estimate (%.3f, %.3f, %.3f), command (%.3f, %.3f, %.3f)\n",
                encoders ? "on " : "off", rad2deg(rms_est(0)), rad2deg(rms_est(1)), rad2deg(rms_est(2)),
                rad2deg(rms_cmd(0)), rad2deg(rms_cmd(1)), rad2deg(rms_cmd(2)));
    for (int i = 0; i < 3; ++i) {
      EXPECT_LT(rms_est(i), 0.25 * rms_cmd(i)) << "axis " << i << (encoders ? " with" : " without") << " encoders";
      EXPECT_LT(rms_est(i), deg2rad(0.2)) << "axis " << i;
    }
    if (encoders) {
      EXPECT_GT(ekf.info().encoder_accepted, 1000);
    }
  }
}

// (3) Unit quaternion, SPD covariance, no NaN: with NaN samples, absurd
// samples (gated and counted) and a long flight on the mismatch plant in wind.
TEST(Ekf, StaysFiniteUnitAndPositiveDefiniteAndGatesAbsurdSamples) {
  const VehicleParams v = paper_vehicle();
  const ScenarioParams sc = load_scenario_file(paper_file("scenario.json"));  // wind on
  const PlantConfig cfg = make_plant_config(v, "mismatch");
  Plant plant(v, sc, cfg, 11);
  const double trim = hover_ratio(plant);
  Ekf ekf;
  ekf.setup(v, settings_for(true));
  ekf.reset(0.0, truth_state(plant.truth(), true));
  std::vector<SensorSample> samples;
  const double dt = 0.1;
  long rejected_before = 0;
  for (int k = 0; k < 80; ++k) {
    const double t0 = k * dt;
    const Input u = hover_schedule(t0, trim);
    samples.clear();
    ASSERT_EQ(plant.step(t0 + dt, u, samples), IntegratorStatus::ok);
    if (k == 30) {
      // A position fix 50 m off and a NaN attitude: gated and skipped.
      for (SensorSample& s : samples) {
        if (s.kind == SensorKind::position) s.v[0] += 50.0;
        if (s.kind == SensorKind::attitude) s.v[1] = std::nan("");
      }
      rejected_before = ekf.info().position_rejected;
    }
    ASSERT_EQ(ekf.update(t0 + dt, samples, u), EkfStatus::ok);
    if (k == 30) {
      EXPECT_EQ(ekf.info().position_rejected, rejected_before + 1);
      EXPECT_GE(ekf.info().non_finite_samples, 1);
      EXPECT_LT(std::abs(ekf.state()(ix::pos) - plant.truth().position_ned_m(0)), 0.2);
    }
    const State& x = ekf.state();
    ASSERT_TRUE(x.allFinite());
    ASSERT_NEAR(x.segment<4>(ix::q).norm(), 1.0, 1e-12);
    ASSERT_TRUE(positive_definite(ekf.covariance())) << "step " << k;
    ASSERT_TRUE(std::isfinite(ekf.mass_kg()));
  }
  const PlantTruth tr = plant.truth();
  EXPECT_LT((ekf.state().segment<3>(ix::pos) - tr.position_ned_m).norm(), 0.1);
  EXPECT_LT(attitude_error(ekf.state().segment<4>(ix::q), tr.q_body_to_ned).norm(), deg2rad(0.5));
  // Mass from the commanded throttle against the plant's fuel (true thrust).
  EXPECT_NEAR(ekf.fuel_kg(), tr.fuel_kg, 1e-3);
  EXPECT_LT(ekf.fuel_kg(), v.fuel_initial_kg);
  // Non-finite commands and an empty interval leave everything finite.
  samples.clear();
  Input bad = Input::Constant(std::nan(""));
  EXPECT_EQ(ekf.update(ekf.time_s() + 0.1, samples, bad), EkfStatus::ok);
  EXPECT_TRUE(ekf.state().allFinite());
  EXPECT_TRUE(positive_definite(ekf.covariance()));
}

// (4) Earth rate: at rest on the pad the gyro reads the Earth rate (about
// 7.29e-5 rad/s at the site), the estimated rate relative to NED is ~0.
TEST(Ekf, CompensatesEarthRateAtRest) {
  const VehicleParams v = paper_vehicle();
  const ScenarioParams sc = calm_scenario();
  PlantConfig cfg = make_plant_config(v, "ideal");
  cfg.sensor_noise = false;
  Plant plant(v, sc, cfg, 5);
  Input u = Input::Zero();
  u(3) = 0.8 * hover_ratio(plant);  // pressed onto the ground
  EkfSettings es = settings_for(false);
  Ekf ekf, ekf_no_rotation;
  ekf.setup(v, es);
  es.earth_rotation = false;
  ekf_no_rotation.setup(v, es);
  const State x0 = truth_state(plant.truth(), false);
  ekf.reset(0.0, x0);
  ekf_no_rotation.reset(0.0, x0);
  std::vector<SensorSample> samples;
  Vec3 gyro = Vec3::Zero();
  for (int k = 0; k < 30; ++k) {
    samples.clear();
    plant.step((k + 1) * 0.1, u, samples);
    for (const SensorSample& s : samples)
      if (s.kind == SensorKind::imu) gyro = Vec3(s.v[0], s.v[1], s.v[2]);
    ekf.update((k + 1) * 0.1, samples, u);
    ekf_no_rotation.update((k + 1) * 0.1, samples, u);
  }
  const double we = wgs84::kEarthRate_rad_s;
  EXPECT_NEAR(gyro.norm(), we, 0.01 * we);
  EXPECT_LT(plant.truth().omega_body_rad_s.norm(), 0.01 * we);
  EXPECT_LT(ekf.state().segment<3>(ix::omega).norm(), 0.02 * we);
  EXPECT_LT(ekf.gyro_bias_rad_s().norm(), 0.02 * we);
  // Without the Earth-rate model the filter reads the Earth rate as motion (or bias).
  EXPECT_GT((ekf_no_rotation.state().segment<3>(ix::omega) + ekf_no_rotation.gyro_bias_rad_s()).norm(), 0.9 * we);
}
