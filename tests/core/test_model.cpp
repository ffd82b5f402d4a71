// The vehicle model (eqs. 1-17) checked against physics written out here:
// equilibria, exact kinematics, conservation laws, analytic linear responses,
// the worked signs of DESIGN.md, and finite differences.
#include <gtest/gtest.h>

#include <complex>

#include "test_support.hpp"
#include "vtvl/model.hpp"
#include "vtvl/open_loop.hpp"
#include "vtvl/quaternion.hpp"

using namespace vtvl;
using vtvl_test::edited_vehicle;
using vtvl_test::paper_vehicle;

namespace {

VecX with_fuel(const State& x, double fuel) {
  VecX out(kNxFuel);
  out << x, fuel;
  return out;
}

Input hover_input(const VehicleModel& m, double mass) {
  Input u = Input::Zero();
  u(iu::throttle) = m.hover_trim(mass).throttle_ratio;
  return u;
}

OpenLoopSettings tight(double dt_out = 0.001) {
  OpenLoopSettings s;
  s.rtol = 1e-10;
  s.atol = 1e-12;
  s.output_dt_s = dt_out;
  s.renormalize_quaternion = false;
  return s;
}

}  // namespace

TEST(Model, HoverTrimIsAnEquilibrium) {
  const VehicleModel m(paper_vehicle());
  const MassProperties mp = m.mass_properties(0.5);
  const State x = m.hover_state(mp.mass_kg);
  const Input u = hover_input(m, mp.mass_kg);
  State dx;
  m.derivative(x, u, mp, Environment{}, dx);
  EXPECT_LT(dx.cwiseAbs().maxCoeff(), 1e-12);
  // thrust = weight
  const double thrust = m.thrust_each_N(x) * 2;
  EXPECT_NEAR(thrust, mp.mass_kg * kStandardGravity, 1e-9);
  const Wrench w = m.wrench(x, mp, Environment{});
  EXPECT_NEAR(w.force_body_N(0), mp.mass_kg * kStandardGravity, 1e-9);
  EXPECT_LT(w.moment_body_Nm.norm(), 1e-12);
}

TEST(Model, FreeFallFollowsExactKinematics) {
  VehicleParams v = paper_vehicle();
  const VehicleModel m(v, kStandardGravity, /*drag=*/false);
  State x = m.hover_state(4.638);
  x(ix::throttle) = 0;  // sigma(0) = 0: no thrust
  x.segment<3>(ix::vel) << 1.0, -0.5, 0.0;
  const Input u = Input::Zero();
  const double T = 3.0;
  const auto r = simulate_open_loop(m, with_fuel(x, 0.5), {0.0}, {u}, T, tight(0.5));
  ASSERT_EQ(r.status, IntegratorStatus::ok);
  for (size_t i = 0; i < r.time_s.size(); ++i) {
    const double t = r.time_s[i];
    const VecX& s = r.states[i];
    EXPECT_NEAR(s(ix::pos + 0), 1.0 * t, 1e-9);
    EXPECT_NEAR(s(ix::pos + 1), -0.5 * t, 1e-9);
    EXPECT_NEAR(s(ix::pos + 2), 0.5 * kStandardGravity * t * t, 1e-8);
    EXPECT_NEAR(s(ix::vel + 2), kStandardGravity * t, 1e-9);
  }
}

TEST(Model, TorqueFreeSpinConservesMomentumAndEnergy) {
  // An asymmetric body, no thrust, no fuel flow: angular momentum in the
  // inertial frame and rotational energy are invariants of eq. 16.
  const VehicleParams v = edited_vehicle([](nlohmann::json& j) {
    j["mass"].erase("dry_kg");
    j["mass"].erase("cg_dry_body_m");
    j["mass"].erase("inertia_dry_kgm2");
    j["mass"]["structure"]["inertia_about_own_cg_kgm2"] = {{0.20, 0.004, -0.002}, {0.004, 0.30, 0.01}, {-0.002, 0.01, 0.45}};
    j["engines"]["fuel_flow"]["idle_kg_s"] = 0.0;
  });
  const VehicleModel m(v, kStandardGravity, false);
  const MassProperties mp = m.mass_properties(0.5);
  State x = State::Zero();
  x.segment<4>(ix::q) = Vec4(0.9, 0.1, -0.3, 0.2).normalized();
  x.segment<3>(ix::omega) << 1.0, 0.3, -0.6;
  OpenLoopSettings s = tight(1.0);
  s.rtol = 1e-13;
  s.atol = 1e-14;
  const auto r = simulate_open_loop(m, with_fuel(x, 0.5), {0.0}, {Input::Zero()}, 60.0, s);
  ASSERT_EQ(r.status, IntegratorStatus::ok);
  auto momentum = [&](const VecX& st) {
    const Vec4 q = st.segment<4>(ix::q);
    return Vec3(quat_to_rotation<double>(q) * (mp.inertia_kgm2 * Vec3(st.segment<3>(ix::omega))));
  };
  auto energy = [&](const VecX& st) {
    const Vec3 w = st.segment<3>(ix::omega);
    return 0.5 * w.dot(mp.inertia_kgm2 * w);
  };
  const Vec3 L0 = momentum(r.states.front());
  const double E0 = energy(r.states.front());
  ASSERT_NEAR(r.time_s.back(), 60.0, 1e-12);
  for (const VecX& st : r.states) {
    EXPECT_LT((momentum(st) - L0).norm() / L0.norm(), 1e-9);
    EXPECT_LT(std::abs(energy(st) - E0) / E0, 1e-9);
    EXPECT_LT(std::abs(st.segment<4>(ix::q).norm() - 1.0), 1e-9);
  }
}

TEST(Model, ThrottlePolesEqualAnalytic) {
  const VehicleParams v = paper_vehicle();
  const VehicleModel m(v);
  const MassProperties mp = m.mass_properties(0.5);
  const State x = m.hover_state(mp.mass_kg);
  State dx;
  StateMatrix A;
  InputMatrix B;
  m.jacobians(x, hover_input(m, mp.mass_kg), mp, Environment{}, dx, A, B);
  const Eigen::Matrix2d At = A.block<2, 2>(ix::throttle, ix::throttle);
  // Analytic: xi'' = kc (sigma_u - sigma(xi)) - kc xi'  =>  s^2 + kc s + kc sigma'(xi*) = 0.
  const double kc = v.throttle_kc, ke = v.throttle_ke;
  const double xi = x(ix::throttle);
  const double dsigma = ke * std::exp(ke * xi) / (std::exp(ke) - 1.0);
  const std::complex<double> disc = std::sqrt(std::complex<double>(kc * kc - 4 * kc * dsigma));
  const std::complex<double> p1 = (-kc + disc) / 2.0, p2 = (-kc - disc) / 2.0;
  Eigen::EigenSolver<Eigen::Matrix2d> es(At);
  std::vector<std::complex<double>> got{es.eigenvalues()(0), es.eigenvalues()(1)};
  std::sort(got.begin(), got.end(), [](auto a, auto b) { return a.real() > b.real(); });
  EXPECT_NEAR(std::abs(got[0] - p1), 0.0, 1e-6);
  EXPECT_NEAR(std::abs(got[1] - p2), 0.0, 1e-6);
  // The throttle input enters only the throttle-rate row, with gain kc.
  EXPECT_NEAR(B(ix::throttle_rate, iu::throttle), kc, 1e-12);
}

TEST(Model, SmallThrottleStepFollowsLinearisedResponse) {
  const VehicleParams v = paper_vehicle();
  const VehicleModel m(v);
  const double mass = m.mass_properties(0.5).mass_kg;
  const State x = m.hover_state(mass);
  Input u = hover_input(m, mass);
  const double sigma0 = u(iu::throttle), step = 0.01;
  u(iu::throttle) += step;
  const auto r = simulate_open_loop(m, with_fuel(x, 0.5), {0.0}, {u}, 3.0, tight(0.01));
  const double kc = v.throttle_kc, ke = v.throttle_ke;
  const double dsigma = ke * std::exp(ke * x(ix::throttle)) / (std::exp(ke) - 1.0);
  // Linear: sigma follows the step through 1/(s^2/(kc sigma') + s/sigma' + 1): real poles here.
  const double disc = std::sqrt(kc * kc - 4 * kc * dsigma);
  ASSERT_GT(kc * kc - 4 * kc * dsigma, 0.0);
  const double p1 = (-kc + disc) / 2, p2 = (-kc - disc) / 2;
  double worst = 0;
  for (size_t i = 0; i < r.time_s.size(); ++i) {
    const double t = r.time_s[i];
    const double lin = step * (1.0 - (p2 * std::exp(p1 * t) - p1 * std::exp(p2 * t)) / (p2 - p1));
    const double got = m.effective_throttle(r.states[i](ix::throttle)) - sigma0;
    worst = std::max(worst, std::abs(got - lin));
  }
  EXPECT_LT(worst, 0.02 * step);
  EXPECT_NEAR(m.effective_throttle(r.states.back()(ix::throttle)) - sigma0, step, 0.02 * step);
}

TEST(Model, GimbalStepHasConfiguredOvershootAndFrequency) {
  const VehicleParams v = paper_vehicle();
  const VehicleModel m(v);
  const double mass = m.mass_properties(0.5).mass_kg;
  for (int axis = 0; axis < 3; ++axis) {
    Input u = hover_input(m, mass);
    const double step = 0.02;
    u(iu::gimbal + axis) = step;
    const auto r = simulate_open_loop(m, with_fuel(m.hover_state(mass), 0.5), {0.0}, {u}, 0.5, tight(1e-5));
    double peak = -1, t_peak = 0;
    for (size_t i = 0; i < r.time_s.size(); ++i) {
      const double d = r.states[i](ix::gimbal + axis);
      if (d > peak) {
        peak = d;
        t_peak = r.time_s[i];
      }
    }
    const double zeta = v.servo[axis].damping_ratio;
    const double wn = 2 * kPi * v.servo[axis].natural_freq_hz;
    const double overshoot = (peak - step) / step;
    const double expected_overshoot = std::exp(-kPi * zeta / std::sqrt(1 - zeta * zeta));
    EXPECT_NEAR(overshoot, expected_overshoot, 0.02 * expected_overshoot) << "axis " << axis;
    const double wn_measured = kPi / (t_peak * std::sqrt(1 - zeta * zeta));
    EXPECT_NEAR(wn_measured, wn, 0.02 * wn) << "axis " << axis;
  }
}

TEST(Model, PositivePitchGimbalPushesSouthThenVehicleGoesNorth) {
  // Hover: body +x up, +y east, +z north. A positive pitch-gimbal angle tilts
  // the thrust toward body -z (south); the engines sit 0.39 m below the CG, so
  // the moment about body y is negative, which turns body +x toward north.
  const VehicleModel m(paper_vehicle(), kStandardGravity, false);
  const MassProperties mp = m.mass_properties(0.5);
  State x = m.hover_state(mp.mass_kg);
  const Mat3 R = quat_to_rotation<double>(x.segment<4>(ix::q));
  EXPECT_NEAR((R * Vec3::UnitX() - Vec3(0, 0, -1)).norm(), 0, 1e-7);  // body x up
  EXPECT_NEAR((R * Vec3::UnitY() - Vec3(0, 1, 0)).norm(), 0, 1e-7);   // body y east
  EXPECT_NEAR((R * Vec3::UnitZ() - Vec3(1, 0, 0)).norm(), 0, 1e-7);   // body z north
  x(ix::gimbal + 1) = deg2rad(3);
  State dx;
  m.derivative(x, hover_input(m, mp.mass_kg), mp, Environment{}, dx);
  const double weight = mp.mass_kg * kStandardGravity;
  EXPECT_NEAR(dx(ix::vel + 0), -weight * std::sin(deg2rad(3)) / mp.mass_kg, 1e-9);  // south
  EXPECT_NEAR(dx(ix::vel + 1), 0.0, 1e-12);
  const double lever = 0.40 - 0.01;
  const double My = -lever * weight * std::sin(deg2rad(3));
  EXPECT_NEAR(m.wrench(x, mp, Environment{}).moment_body_Nm(1), My, 2e-3 * std::abs(My));
  EXPECT_LT(dx(ix::omega + 1), 0.0);

  // Fly it: a held +3 deg pitch command; the first push is south, after a
  // moment the tilted thrust axis accelerates the vehicle north.
  Input u = hover_input(m, mp.mass_kg);
  u(iu::gimbal + 1) = deg2rad(3);
  const auto r = simulate_open_loop(m, with_fuel(m.hover_state(mp.mass_kg), 0.5), {0.0}, {u}, 1.5, tight(0.01));
  double vn_min = 0;
  for (const VecX& s : r.states) vn_min = std::min(vn_min, s(ix::vel));
  EXPECT_LT(vn_min, 0.0);
  const VecX& end = r.states.back();
  const Mat3 Rend = quat_to_rotation<double>(Vec4(end.segment<4>(ix::q)));
  EXPECT_GT((Rend * Vec3::UnitX())(0), 0.05);  // thrust axis leans north
  EXPECT_GT(end(ix::vel + 0), 0.0);            // now moving north
}

TEST(Model, PositiveTrimGivesNegativeRollMoment) {
  // The trim turns each engine about its own radial y axis: each thrust gets a
  // tangential component T sin(dx) at radius r, all in the same sense, a couple
  // of -n r T sin(dx) about body x.
  const VehicleModel m(paper_vehicle());
  const MassProperties mp = m.mass_properties(0.5);
  State x = m.hover_state(mp.mass_kg);
  x(ix::gimbal + 0) = deg2rad(3);
  const double T_each = mp.mass_kg * kStandardGravity / 2;
  const double expected = -2 * 0.125 * T_each * std::sin(deg2rad(3));
  const Wrench w = m.wrench(x, mp, Environment{});
  EXPECT_NEAR(w.moment_body_Nm(0), expected, 1e-4);
  EXPECT_NEAR(w.moment_body_Nm(0), -0.30, 0.01);
  EXPECT_LT(w.moment_body_Nm.tail<2>().norm(), 1e-6);  // a pure roll couple
}

TEST(Model, DragOpposesAirRelativeVelocity) {
  const VehicleParams v = paper_vehicle();
  const VehicleModel m(v);
  const MassProperties mp = m.mass_properties(0.5);
  State x = m.hover_state(mp.mass_kg);
  x(ix::throttle) = 0;
  Environment env;
  env.wind_ned_m_s = Vec3(0, 3.0, 0);  // 3 m/s wind toward east; vehicle at rest
  env.air_density_kg_m3 = 1.2;
  const Wrench w = m.wrench(x, mp, env);
  // Body y is east in hover: the air moves +y relative to the body; drag pushes +y.
  const double expected = 0.5 * 1.2 * v.cda_body_m2(1) * 9.0;
  EXPECT_NEAR(w.force_body_N(1), expected, 1e-9);
  // Centre of pressure 0.05 m below the CG (body -x): moment r x F about body z.
  const double arm = v.center_of_pressure_body_m(0) - mp.cg_body_m(0);
  EXPECT_NEAR(w.moment_body_Nm(2), arm * expected, 1e-9);
}

TEST(Model, AdJacobiansMatchCentralDifferences) {
  const VehicleParams v = paper_vehicle();
  const VehicleModel m(v);
  const MassProperties mp = m.mass_properties(0.3);
  Environment env;
  env.wind_ned_m_s = Vec3(1.0, -2.0, 0.5);
  std::srand(7);
  for (int trial = 0; trial < 5; ++trial) {
    State x = State::Random();
    x.segment<4>(ix::q).normalize();
    x.segment<3>(ix::gimbal) *= 0.2;
    x(ix::throttle) = 0.5 + 0.3 * x(ix::throttle);
    Input u = Input::Random() * 0.2;
    u(iu::throttle) = 0.8;
    State f0;
    StateMatrix A;
    InputMatrix B;
    m.jacobians(x, u, mp, env, f0, A, B);
    State fd;
    m.derivative(x, u, mp, env, fd);
    EXPECT_LT((f0 - fd).cwiseAbs().maxCoeff(), 1e-12);
    const double h = 1e-6;
    double scale = std::max(1.0, std::max(A.cwiseAbs().maxCoeff(), B.cwiseAbs().maxCoeff()));
    for (int j = 0; j < kNx + kNu; ++j) {
      State xp = x, xm = x;
      Input up = u, um = u;
      if (j < kNx) {
        xp(j) += h;
        xm(j) -= h;
      } else {
        up(j - kNx) += h;
        um(j - kNx) -= h;
      }
      State fp, fm;
      m.derivative(xp, up, mp, env, fp);
      m.derivative(xm, um, mp, env, fm);
      const State col = (fp - fm) / (2 * h);
      const State ad = j < kNx ? State(A.col(j)) : State(B.col(j - kNx));
      EXPECT_LT((col - ad).cwiseAbs().maxCoeff() / scale, 1e-6) << "column " << j;
    }
  }
}
