// Tests of the gimbal backlash in the NMPC prediction (II-naive, nmpc.hpp):
// the smooth play against the exact clamp and its derivatives against finite
// differences, the NMPC's sensitivities (condensed G_k and the sparse
// shooting rows of the NLP) against central differences of the whole
// prediction, zero half-width = the NMPC without the play, SQP convergence
// to the KKT tolerance with the play, and the settings' refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "control/nmpc_play.hpp"
#include "control/nmpc_workspace.hpp"
#include "test_support.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/model.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/quaternion.hpp"

namespace {

using namespace vtvl;

struct Paper {
  VehicleParams vehicle = vtvl_test::paper_vehicle();
  ControllerParams controller = load_controller_file(vtvl_test::paper_file("controller.json"));
  VehicleModel model{vehicle, kStandardGravity, false};
  double mass = model.mass_properties(vehicle.fuel_initial_kg).mass_kg;
  NmpcSettings settings(bool play) const {
    NmpcSettings s = nmpc_settings(controller.nmpc);
    s.max_solve_time_s = 0;
    s.prediction_backlash = play;
    s.prediction_backlash_half_width_rad = Vec3(deg2rad(1), deg2rad(2), deg2rad(2));
    return s;
  }
};

Reference step_reference(const Vec3& p) {
  Reference r;
  r.waypoints.push_back(Waypoint{0.0, p});
  return r;
}


TEST(NmpcPlay, SmoothPlayIsTheClampWithinEpsLn2AndItsDerivativesMatchFiniteDifferences) {
  std::mt19937 gen(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  const double hw = deg2rad(2), eps = 0.05 * hw;
  double err_max = 0;
  for (int t = 0; t < 2000; ++t) {
    const double p = 3 * hw * U(gen), u = 3 * hw * U(gen);
    double dp, du;
    const double v = nmpc::smooth_play(p, u, hw, eps, dp, du);
    const double e = std::abs(v - nmpc::exact_play(p, u, hw));
    err_max = std::max(err_max, e);
    EXPECT_LE(e, eps * std::log(2.0) * (1 + 1e-12)) << "p " << p << " u " << u;
    const double h = 1e-7 * hw;
    double a, b;
    const double fdp = (nmpc::smooth_play(p + h, u, hw, eps, a, b) - nmpc::smooth_play(p - h, u, hw, eps, a, b)) / (2 * h);
    const double fdu = (nmpc::smooth_play(p, u + h, hw, eps, a, b) - nmpc::smooth_play(p, u - h, hw, eps, a, b)) / (2 * h);
    EXPECT_NEAR(dp, fdp, 1e-6) << "p " << p << " u " << u;
    EXPECT_NEAR(du, fdu, 1e-6) << "p " << p << " u " << u;
    EXPECT_NEAR(dp + du, 1.0, 1e-12);  // the play moves with a common shift of p and u
  }
  // The bound is attained at the corners (|p - u| = hw).
  double dp, du;
  EXPECT_NEAR(std::abs(nmpc::smooth_play(0.0, hw, hw, eps, dp, du) - 0.0), eps * std::log(2.0), 1e-12);
  EXPECT_GT(err_max, 0.9 * eps * std::log(2.0));
  // Deep inside the play v = p; far outside v = u -+ hw.
  EXPECT_NEAR(nmpc::smooth_play(0.1 * hw, 0.0, hw, eps, dp, du), 0.1 * hw, 1e-6 * hw);
  EXPECT_NEAR(dp, 1.0, 1e-6);
  EXPECT_NEAR(nmpc::smooth_play(-5 * hw, 0.0, hw, eps, dp, du), -hw, 1e-12);
  EXPECT_NEAR(du, 1.0, 1e-12);
  // hw = 0: no play at all.
  EXPECT_EQ(nmpc::smooth_play(0.3, 0.1, 0.0, 0.0, dp, du), 0.1);
  EXPECT_EQ(dp, 0.0);
  EXPECT_EQ(du, 1.0);
}

// Rollout of the prediction with the play from x_hat under the blocked U.
MatX rollout(Nmpc::Impl& w, const MatX& U) {
  MatX V(kNu, w.lay.nb), X(kNx, w.lay.N + 1);
  w.effective_inputs(U, V, false);
  X.col(0) = w.xhat;
  State xn;
  for (int k = 0; k < w.lay.N; ++k) {
    w.pred.simulate(X.col(k), V.col(w.lay.block_of[k]), xn);
    X.col(k + 1) = xn;
  }
  return X;
}

TEST(NmpcBacklash, SensitivitiesMatchCentralDifferencesOfThePrediction) {
  Paper p;
  const Reference ref = step_reference(Vec3(0.3, -0.6, -1.0));
  std::mt19937 gen(17);
  std::uniform_real_distribution<double> Ud(-1.0, 1.0);
  for (const std::vector<int>& blocks : {std::vector<int>{4, 2}, std::vector<int>{2, 2, 1, 3}}) {
    NmpcSettings s = p.settings(true);
    s.control_horizon_blocks = blocks;
    Nmpc::Impl w;
    w.setup(p.vehicle, s, &ref);
    const Vec3 hw = s.prediction_backlash_half_width_rad;
    for (int trial = 0; trial < 3; ++trial) {
      w.set_mass(p.mass);
      w.xhat = vtvl_test::random_near_hover(p.model, p.mass, gen);
      for (int i = 0; i < 3; ++i) w.p0(i) = 0.5 * hw(i) * Ud(gen);
      // Commands around the play's edges so that it is partly engaged.
      const double hover = p.model.hover_trim(p.mass).throttle_ratio;
      for (int b = 0; b < w.lay.nb; ++b) {
        for (int i = 0; i < 3; ++i) w.U(i, b) = w.p0(i) + hw(i) * (trial == 0 ? (b % 2 ? -1.0 : 1.0) : 1.5 * Ud(gen));
        w.U(3, b) = hover + 0.02 * Ud(gen);
      }
      w.X = rollout(w, w.U);
      w.linearise();
      EXPECT_LT(w.D.cwiseAbs().maxCoeff(), 1e-14);
      const int nU = w.lay.nb * kNu;
      const double h = 1e-7;
      for (int c = 0; c < nU; ++c) {
        MatX Up = w.U, Um = w.U;
        Up(c % kNu, c / kNu) += h;
        Um(c % kNu, c / kNu) -= h;
        const MatX fd = (rollout(w, Up) - rollout(w, Um)) / (2 * h);
        for (int k = 1; k <= w.lay.N; ++k)
          for (int r = 0; r < kNx; ++r)
            EXPECT_NEAR(w.cond.G[k](r, c), fd(r, k), 1e-5 * (1 + std::abs(fd(r, k))))
                << "blocks " << blocks.size() << " trial " << trial << " k " << k << " state " << r << " input " << c;
        // The NLP's shooting rows (sparse layout): dF(x_k, v_b(k)(U))/dU_j at the fixed x_k.
        MatX Vp(kNu, w.lay.nb), Vm(kNu, w.lay.nb);
        w.effective_inputs(Up, Vp, false);
        w.effective_inputs(Um, Vm, false);
        const int j = c / kNu, col = w.lay.u_off[j] + c % kNu;
        for (int k = 0; k < w.lay.N; ++k) {
          State fp, fm;
          const int b = w.lay.block_of[k];
          w.pred.simulate(w.X.col(k), Vp.col(b), fp);
          w.pred.simulate(w.X.col(k), Vm.col(b), fm);
          const State fdk = (fp - fm) / (2 * h);
          for (int r = 0; r < kNx; ++r)
            EXPECT_NEAR(w.lay.A.coeff(w.lay.row_dyn + k * kNx + r, col), fdk(r), 1e-5 * (1 + std::abs(fdk(r))))
                << "shooting row k " << k << " state " << r << " input " << c;
        }
      }
    }
  }
}

// hw = 0 turns the play off exactly: the steps are those of the NMPC without it.
TEST(NmpcBacklash, ZeroHalfWidthGivesTheStepWithoutThePlay) {
  Paper p;
  const Reference ref = step_reference(Vec3(0.3, -0.6, -1.0));
  for (const NmpcMethod method : {NmpcMethod::sqp, NmpcMethod::rti}) {
    NmpcSettings s0 = p.settings(false), s1 = p.settings(true);
    s0.method = s1.method = method;
    s1.prediction_backlash_half_width_rad.setZero();
    Nmpc n0, n1;
    n0.setup(p.vehicle, s0, &ref);
    n1.setup(p.vehicle, s1, &ref);
    nmpc::Prediction plant;
    plant.model = &p.model;
    plant.mp = p.model.mass_properties(p.model.fuel_for_mass(p.mass));
    State x = p.model.hover_state(p.mass);
    Input u(0, 0, 0, p.model.hover_trim(p.mass).throttle_ratio);
    double du_max = 0;
    for (int k = 0; k < 20; ++k) {
      n1.set_play(Vec3(0.01, -0.02, 0.03));  // irrelevant without play
      Input u0, u1;
      const NmpcStatus st = n0.step(0.1 * k, x, u, p.mass, u0);
      ASSERT_TRUE(is_optimized(st));
      ASSERT_EQ(n1.step(0.1 * k, x, u, p.mass, u1), st) << "step " << k;
      du_max = std::max(du_max, (u1 - u0).cwiseAbs().maxCoeff());
      EXPECT_LT((u1 - u0).cwiseAbs().maxCoeff(), 1e-9) << to_string(method) << " step " << k;
      EXPECT_EQ(n1.info().sqp_iterations, n0.info().sqp_iterations);
      EXPECT_NEAR(n1.info().kkt_residual, n0.info().kkt_residual, 1e-9 * (1 + n0.info().kkt_residual));
      u = u0;
      State xn;
      plant.simulate(x, u, xn);
      x = xn;
    }
    std::printf("%s: hw = 0 vs no play, largest difference of u_0 %.2e\n", to_string(method), du_max);
  }
}

// With the play the SQP still converges to the KKT tolerance (the residual,
// merit and multipliers are those of the transformed dynamics) and the plan
// respects the command bounds.
TEST(NmpcBacklash, SqpConvergesWithThePlay) {
  Paper p;
  const Reference ref = step_reference(Vec3(0.3, -0.6, -1.0));
  NmpcSettings s = p.settings(true);
  s.max_sqp_iterations = 50;
  Nmpc n;
  n.setup(p.vehicle, s, &ref);
  std::mt19937 gen(23);
  std::uniform_real_distribution<double> Ud(-1.0, 1.0);
  int solved = 0;
  for (int trial = 0; trial < 6; ++trial) {
    n.reset();
    const State x0 = vtvl_test::random_near_hover(p.model, p.mass, gen);
    Vec3 play;
    for (int i = 0; i < 3; ++i) play(i) = 0.5 * s.prediction_backlash_half_width_rad(i) * Ud(gen);
    n.set_play(play);
    Input u_prev(0, 0, 0, p.model.hover_trim(p.mass).throttle_ratio);
    u_prev.head<3>() = play;
    Input u;
    const NmpcStatus st = n.step(0.0, x0, u_prev, p.mass, u);
    ASSERT_TRUE(is_optimized(st)) << to_string(st);
    if (st == NmpcStatus::solved) {
      ++solved;
      EXPECT_LE(n.info().kkt_residual, s.tolerance);
    }
    for (int i = 0; i < 3; ++i) {
      EXPECT_LE(std::abs(u(i)), s.gimbal_abs_max_rad(i) + 1e-9);
      EXPECT_LE(std::abs(u(i) - u_prev(i)), s.gimbal_rate_abs_max_rad_s(i) * s.sample_time_s + 1e-9);
    }
  }
  EXPECT_GE(solved, 5);
}

TEST(NmpcBacklash, SettingsRefuseTheSparseQpAndBadWidths) {
  Paper p;
  NmpcSettings s = p.settings(true);
  s.qp_formulation = NmpcQpFormulation::sparse;
  try {
    Nmpc n;
    n.setup(p.vehicle, s);
    FAIL() << "sparse QP with the backlash accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("qp_formulation"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gimbal_backlash"), std::string::npos) << e.what();
  }
  s = p.settings(true);
  s.prediction_backlash_half_width_rad(1) = -0.01;
  EXPECT_THROW(s.validate(), InputError);
  s = p.settings(true);
  s.prediction_backlash_smoothing = 0;
  EXPECT_THROW(s.validate(), InputError);
}

}  // namespace
