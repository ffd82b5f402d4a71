// Tests of the NMPC (paper section 3, Table 1): RK4 sensitivities against
// finite differences, KKT convergence from random states near hover, the
// constraints, move blocking, no heap allocation in step(), a closed loop on
// the prediction model itself, and the safe command on garbage input.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <random>

#include "control/nmpc_prediction.hpp"
#include "test_support.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/model.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/quaternion.hpp"
#include "vtvl/vtvl.h"

#include "alloc_counter.hpp"

using vtvl_test::g_count_mallocs;
using vtvl_test::g_mallocs;

namespace {

using namespace vtvl;

struct Paper {
  VehicleParams vehicle = vtvl_test::paper_vehicle();
  ControllerParams controller = load_controller_file(vtvl_test::paper_file("controller.json"));
  VehicleModel model{vehicle, kStandardGravity, false};
  double mass = model.mass_properties(vehicle.fuel_initial_kg).mass_kg;
  NmpcSettings settings() const {
    NmpcSettings s = nmpc_settings(controller.nmpc);
    s.max_solve_time_s = 0;  // tests never depend on time
    return s;
  }
};

Reference step_reference(const Vec3& p) {
  Reference r;
  r.waypoints.push_back(Waypoint{0.0, p});
  return r;
}

Input hover_input(const VehicleModel& m, double mass) { return Input(0, 0, 0, m.hover_trim(mass).throttle_ratio); }


// Constraint checks on the returned plan.
void expect_plan_feasible(const NmpcSettings& s, const NmpcSolution& sol, const Input& u_prev, double tol) {
  const int N = s.horizon;
  for (int k = 0; k < N; ++k) {
    const Input uk = sol.u.col(k);
    const Input ukm = k == 0 ? u_prev : Input(sol.u.col(k - 1));
    for (int i = 0; i < 3; ++i) {
      EXPECT_LE(std::abs(uk(i)), s.gimbal_abs_max_rad(i) + tol) << "k " << k << " axis " << i;
      EXPECT_LE(std::abs(uk(i) - ukm(i)), s.gimbal_rate_abs_max_rad_s(i) * s.sample_time_s + tol) << "k " << k;
    }
    EXPECT_GE(uk(3), s.throttle_min - tol);
    EXPECT_LE(uk(3), s.throttle_max + tol);
  }
  EXPECT_GE(sol.slack, -tol);
  for (int k = 1; k <= N; ++k) {
    const Output y = sol.y.col(k);
    for (int i = 0; i < 3; ++i) EXPECT_LE(std::abs(y(i)), s.omega_abs_max_rad_s(i) + sol.slack + tol);
    EXPECT_LE(y(5), s.position_down_max_m + sol.slack + tol);
    for (int i = 0; i < 2; ++i) EXPECT_LE(std::abs(y(6 + i)), s.velocity_horizontal_abs_max_m_s(i) + sol.slack + tol);
  }
}

TEST(NmpcPrediction, SensitivityMatchesFiniteDifferences) {
  Paper p;
  nmpc::Prediction pred;
  pred.model = &p.model;
  pred.mp = p.model.mass_properties(p.vehicle.fuel_initial_kg);
  std::mt19937 gen(3);
  const State x = vtvl_test::random_near_hover(p.model, p.mass, gen);
  Input u = hover_input(p.model, p.mass);
  u.head<3>() << 0.02, -0.05, 0.04;
  State xn;
  nmpc::Sens S;
  pred.simulate_with_sensitivity(x, u, xn, S);
  State xs;
  pred.simulate(x, u, xs);
  EXPECT_LT((xs - xn).cwiseAbs().maxCoeff(), 1e-14);
  const double h = 1e-6;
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
    pred.simulate(xp, up, fp);
    pred.simulate(xm, um, fm);
    const State fd = (fp - fm) / (2 * h);
    for (int i = 0; i < kNx; ++i) EXPECT_NEAR(S(i, j), fd(i), 1e-6 * (1 + std::abs(fd(i)))) << i << "," << j;
  }
}

// The hand-written block Jacobians of the drag-free prediction model against
// the forward-mode AD Jacobians of VehicleModel::jacobians, at random states
// (attitudes anywhere, gimbal and throttle off trim) and with disturbances.
TEST(NmpcPrediction, AnalyticJacobianMatchesAutoDiff) {
  Paper p;
  nmpc::Prediction pred;
  pred.model = &p.model;
  pred.mp = p.model.mass_properties(0.5 * p.vehicle.fuel_initial_kg);
  pred.env.force_disturbance_ned_N = Vec3(3, -2, 5);
  pred.env.moment_disturbance_body_Nm = Vec3(0.5, -0.2, 0.1);
  std::mt19937 gen(11);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    State x;
    for (int i = 0; i < kNx; ++i) x(i) = U(gen);
    x.segment<4>(ix::q) *= 1.0 + 0.05 * U(gen);  // not exactly unit: the model must not assume it
    x.segment<3>(ix::gimbal) *= 0.3;
    x(ix::throttle) = 0.7 + 0.3 * U(gen);
    const Input u(0.1 * U(gen), 0.2 * U(gen), 0.2 * U(gen), 0.75 + 0.2 * U(gen));
    State dx_ad, dx_an;
    StateMatrix A_ad, A_an;
    InputMatrix B_ad, B_an;
    p.model.jacobians(x, u, pred.mp, pred.env, dx_ad, A_ad, B_ad);
    pred.analytic_jacobians(x, u, dx_an, A_an, B_an);
    // Entry by entry, relative to each entry's own size.
    auto rel = [](const auto& ref, const auto& got) {
      return ((ref - got).cwiseAbs().array() / (1.0 + ref.cwiseAbs().array())).maxCoeff();
    };
    EXPECT_LT(rel(dx_ad, dx_an), 1e-10) << trial;
    EXPECT_LT(rel(A_ad, A_an), 1e-10) << trial;
    EXPECT_LT(rel(B_ad, B_an), 1e-10) << trial;
    EXPECT_GT((A_ad.cwiseAbs().block<3, 4>(ix::vel, ix::q).maxCoeff()), 1.0);  // the blocks compared are not trivially zero
  }
}

// The structured RK4 chain against the dense chain over the AD Jacobians
// (the former implementation, written out here as the oracle).
TEST(NmpcPrediction, StructuredSensitivityMatchesDenseAdChain) {
  Paper p;
  nmpc::Prediction pred;
  pred.model = &p.model;
  pred.mp = p.model.mass_properties(p.vehicle.fuel_initial_kg);
  pred.env.moment_disturbance_body_Nm = Vec3(0.3, 0.1, -0.2);
  std::mt19937 gen(5);
  for (int trial = 0; trial < 10; ++trial) {
    const State x = vtvl_test::random_near_hover(p.model, p.mass, gen);
    Input u = hover_input(p.model, p.mass);
    u.head<3>() << 0.01 * trial, -0.03, 0.05;
    State xn;
    nmpc::Sens S;
    pred.simulate_with_sensitivity(x, u, xn, S);
    const double h = pred.sample_time_s / pred.substeps;
    State xs = x, k1, k2, k3, k4, xt;
    StateMatrix A;
    InputMatrix B;
    nmpc::Sens R, d1, d2, d3, d4;
    R.setZero();
    R.leftCols<kNx>().setIdentity();
    for (int s = 0; s < pred.substeps; ++s) {
      p.model.jacobians(xs, u, pred.mp, pred.env, k1, A, B);
      d1 = A * R;
      d1.rightCols<kNu>() += B;
      xt = xs + 0.5 * h * k1;
      p.model.jacobians(xt, u, pred.mp, pred.env, k2, A, B);
      d2 = A * (R + 0.5 * h * d1);
      d2.rightCols<kNu>() += B;
      xt = xs + 0.5 * h * k2;
      p.model.jacobians(xt, u, pred.mp, pred.env, k3, A, B);
      d3 = A * (R + 0.5 * h * d2);
      d3.rightCols<kNu>() += B;
      xt = xs + h * k3;
      p.model.jacobians(xt, u, pred.mp, pred.env, k4, A, B);
      d4 = A * (R + h * d3);
      d4.rightCols<kNu>() += B;
      xs += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      R += (h / 6.0) * (d1 + 2.0 * d2 + 2.0 * d3 + d4);
    }
    EXPECT_LT((xs - xn).cwiseAbs().maxCoeff(), 1e-12) << trial;
    EXPECT_LT(((R - S).cwiseAbs().array() / (1.0 + R.cwiseAbs().array())).maxCoeff(), 1e-10) << trial;
  }
}

TEST(Nmpc, SettingsValidation) {
  Paper p;
  NmpcSettings s = p.settings();
  EXPECT_NO_THROW(s.validate(p.vehicle));
  s.rk4_substeps = 3;  // h omega_n = 0.0333 * 62.8 = 2.09 > 1.6
  EXPECT_THROW(s.validate(p.vehicle), InputError);
  s = p.settings();
  s.control_horizon_blocks = {4, 5};
  try {
    s.validate();
    FAIL() << "blocks summing to more than N accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key_path(), "control_horizon_blocks");
  }
  s = p.settings();
  s.weights.slack = 0;
  EXPECT_THROW(s.validate(), InputError);
  s = p.settings();
  s.throttle_min = 1.2;
  EXPECT_THROW(s.validate(), InputError);
  Nmpc n;
  EXPECT_THROW(n.setup(p.vehicle, s), InputError);
}

void converges_from_random_states(NmpcQpFormulation formulation) {
  Paper p;
  NmpcSettings s = p.settings();
  s.max_sqp_iterations = 30;
  s.qp_formulation = formulation;
  const Reference ref = step_reference(Vec3(0.2, -0.3, -0.5));
  Nmpc nmpc;
  nmpc.setup(p.vehicle, s, &ref);
  if (formulation == NmpcQpFormulation::sparse) {
    EXPECT_EQ(nmpc.dims().num_variables, (8 + 1) * kNx + 2 * kNu + 1);
    EXPECT_EQ(nmpc.dims().num_constraints, (8 + 1) * kNx + 2 * (kNu + 3) + 8 * 11 + 1);
  } else {
    EXPECT_EQ(nmpc.dims().num_variables, 2 * kNu + 1);
    EXPECT_EQ(nmpc.dims().num_constraints, 2 * (kNu + 3) + 8 * 11 + 1);
  }
  std::mt19937 gen(2024);
  for (int trial = 0; trial < 20; ++trial) {
    nmpc.reset();
    const State x0 = vtvl_test::random_near_hover(p.model, p.mass, gen);
    const Input u_prev = hover_input(p.model, p.mass);
    Input u;
    const NmpcStatus st = nmpc.step(0.0, x0, u_prev, p.mass, u);
    const NmpcInfo& info = nmpc.info();
    EXPECT_EQ(st, NmpcStatus::solved) << "trial " << trial << ": " << to_string(st) << " kkt " << info.kkt_residual;
    EXPECT_LE(info.kkt_residual, 1e-6) << "trial " << trial;
    EXPECT_EQ(info.command_source, NmpcCommandSource::optimized);
    EXPECT_GE(info.sqp_iterations, 1);
    EXPECT_TRUE(u.allFinite());
    expect_plan_feasible(s, nmpc.solution(), u_prev, 1e-7);
    // The plan is a trajectory of the prediction model: defects at the tolerance.
    nmpc::Prediction pred;
    pred.model = &p.model;
    pred.mp = p.model.mass_properties(p.model.fuel_for_mass(p.mass));
    for (int k = 0; k < s.horizon; ++k) {
      State xn;
      pred.simulate(nmpc.solution().x.col(k), nmpc.solution().u.col(k), xn);
      EXPECT_LT((xn - nmpc.solution().x.col(k + 1)).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial << " k " << k;
    }
    EXPECT_LT((nmpc.solution().x.col(0) - x0).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(Nmpc, ConvergesToKktToleranceFromRandomStatesNearHover) {
  EXPECT_EQ(NmpcSettings{}.qp_formulation, NmpcQpFormulation::condensed);  // the default
  converges_from_random_states(NmpcQpFormulation::condensed);
}
TEST(Nmpc, ConvergesToKktToleranceFromRandomStatesNearHoverSparseQp) {
  converges_from_random_states(NmpcQpFormulation::sparse);
}

// The condensed and the sparse QP formulation take the same steps: the same
// SQP iterates up to the QP tolerance, so the same command, iteration counts
// and NLP KKT residual (full SQP from random states, several block lists; RTI
// along a closed loop, where every step starts from the previous multipliers).
TEST(Nmpc, CondensedAndSparseQpGiveTheSameStep) {
  Paper p;
  const Reference ref = step_reference(Vec3(0.3, -0.6, -1.0));
  std::mt19937 gen(99);
  double du_max = 0;
  for (const std::vector<int>& blocks : {std::vector<int>{4, 2}, std::vector<int>(8, 1), std::vector<int>{3}}) {
    NmpcSettings s = p.settings();
    s.control_horizon_blocks = blocks;
    s.max_sqp_iterations = 30;
    Nmpc nc, ns;
    s.qp_formulation = NmpcQpFormulation::condensed;
    nc.setup(p.vehicle, s, &ref);
    s.qp_formulation = NmpcQpFormulation::sparse;
    ns.setup(p.vehicle, s, &ref);
    for (int trial = 0; trial < 5; ++trial) {
      nc.reset();
      ns.reset();
      const State x0 = vtvl_test::random_near_hover(p.model, p.mass, gen);
      Input u_prev = hover_input(p.model, p.mass);
      u_prev.head<3>() << deg2rad(0.5), -deg2rad(1), deg2rad(1);
      Input uc, us;
      const NmpcStatus st = ns.step(0.0, x0, u_prev, p.mass, us);
      ASSERT_TRUE(is_optimized(st)) << to_string(st);
      ASSERT_EQ(nc.step(0.0, x0, u_prev, p.mass, uc), st);  // solved, or the same cap of 30 iterations
      du_max = std::max(du_max, (uc - us).cwiseAbs().maxCoeff());
      EXPECT_LT((uc - us).cwiseAbs().maxCoeff(), 1e-8) << "trial " << trial;
      EXPECT_EQ(nc.info().sqp_iterations, ns.info().sqp_iterations) << "trial " << trial;
      EXPECT_NEAR(nc.info().kkt_residual, ns.info().kkt_residual, 1e-8) << "trial " << trial;
      if (st == NmpcStatus::solved) {
        EXPECT_LE(nc.info().kkt_residual, 1e-6);
      }
      EXPECT_NEAR(nc.info().cost, ns.info().cost, 1e-8 * (1 + ns.info().cost));
      EXPECT_LT((nc.solution().x - ns.solution().x).cwiseAbs().maxCoeff(), 1e-7) << "trial " << trial;
    }
  }
  // RTI along a closed loop on the prediction model, both fed the same state.
  NmpcSettings s = p.settings();
  s.method = NmpcMethod::rti;
  Nmpc nc, ns;
  s.qp_formulation = NmpcQpFormulation::condensed;
  nc.setup(p.vehicle, s, &ref);
  s.qp_formulation = NmpcQpFormulation::sparse;
  ns.setup(p.vehicle, s, &ref);
  nmpc::Prediction plant;
  plant.model = &p.model;
  plant.mp = p.model.mass_properties(p.model.fuel_for_mass(p.mass));
  State x = p.model.hover_state(p.mass);
  Input u = hover_input(p.model, p.mass);
  for (int k = 0; k < 30; ++k) {
    Input uc, us;
    ASSERT_EQ(nc.step(0.1 * k, x, u, p.mass, uc), NmpcStatus::rti_step);
    ASSERT_EQ(ns.step(0.1 * k, x, u, p.mass, us), NmpcStatus::rti_step);
    du_max = std::max(du_max, (uc - us).cwiseAbs().maxCoeff());
    EXPECT_LT((uc - us).cwiseAbs().maxCoeff(), 1e-8) << "step " << k;
    EXPECT_NEAR(nc.info().kkt_residual, ns.info().kkt_residual, 1e-8 * (1 + ns.info().kkt_residual)) << "step " << k;
    u = us;
    State xn;
    plant.simulate(x, u, xn);
    x = xn;
  }
  std::printf("condensed vs sparse QP: largest difference of u_0 %.2e\n", du_max);
}

// The QP warm start changes the interior-point path only: along a closed
// loop, SQP and RTI with warm-started QPs give the commands of fresh-start
// QPs (to the QP tolerance) and converge to the same KKT tolerance.
TEST(Nmpc, QpWarmStartGivesTheSameCommands) {
  Paper p;
  const Reference ref = step_reference(Vec3(0, -1, -3));
  double du_max = 0;
  long its_warm = 0, its_fresh = 0;
  for (const NmpcMethod method : {NmpcMethod::sqp, NmpcMethod::rti}) {
    NmpcSettings s = p.settings();
    s.method = method;
    Nmpc warm, fresh;
    EXPECT_GT(s.qp_warm_start_shift, 0.0);  // on by default
    warm.setup(p.vehicle, s, &ref);
    s.qp_warm_start_shift = 0;
    fresh.setup(p.vehicle, s, &ref);
    nmpc::Prediction plant;
    plant.model = &p.model;
    plant.mp = p.model.mass_properties(p.model.fuel_for_mass(p.mass));
    State x = p.model.hover_state(p.mass);
    Input u = hover_input(p.model, p.mass);
    for (int k = 0; k < 40; ++k) {
      Input uw, uf;
      const NmpcStatus sw = warm.step(0.1 * k, x, u, p.mass, uw);
      const NmpcStatus sf = fresh.step(0.1 * k, x, u, p.mass, uf);
      ASSERT_TRUE(is_optimized(sw)) << k;
      EXPECT_EQ(sw, sf) << k;
      if (sw == NmpcStatus::solved) {
        EXPECT_LE(warm.info().kkt_residual, s.tolerance);
      }
      EXPECT_EQ(warm.info().qp_warm_fallbacks, 0) << k;
      EXPECT_LT((uw - uf).cwiseAbs().maxCoeff(), 1e-7) << to_string(method) << " step " << k;
      du_max = std::max(du_max, (uw - uf).cwiseAbs().maxCoeff());
      its_warm += warm.info().qp_iterations;
      its_fresh += fresh.info().qp_iterations;
      u = uf;
      State xn;
      plant.simulate(x, u, xn);
      x = xn;
    }
  }
  std::printf("QP warm start: largest difference of u_0 %.2e, IPM iterations %ld (fresh starts %ld)\n", du_max,
              its_warm, its_fresh);
}

TEST(Nmpc, MoveBlocking) {
  Paper p;
  const Reference ref = step_reference(Vec3(0.5, -1.0, -1.0));
  std::mt19937 gen(7);
  const State x0 = vtvl_test::random_near_hover(p.model, p.mass, gen);
  const Input u_prev = hover_input(p.model, p.mass);
  for (const std::vector<int>& blocks : {std::vector<int>{4, 2}, std::vector<int>(8, 1), std::vector<int>{3}}) {
    NmpcSettings s = p.settings();
    s.control_horizon_blocks = blocks;
    s.max_sqp_iterations = 30;
    Nmpc nmpc;
    nmpc.setup(p.vehicle, s, &ref);
    Input u;
    EXPECT_EQ(nmpc.step(0.0, x0, u_prev, p.mass, u), NmpcStatus::solved);
    EXPECT_EQ(nmpc.dims().blocks, static_cast<int>(blocks.size()));
    const MatX& us = nmpc.solution().u;
    // Expected block of each step: the listed lengths, the last extended to N.
    std::vector<int> block_of(8);
    int k0 = 0;
    for (size_t b = 0; b < blocks.size(); ++b) {
      const int len = b + 1 == blocks.size() ? 8 - k0 : blocks[b];
      for (int k = k0; k < k0 + len; ++k) block_of[k] = static_cast<int>(b);
      k0 += len;
    }
    for (int k = 1; k < 8; ++k) {
      const double d = (us.col(k) - us.col(k - 1)).cwiseAbs().maxCoeff();
      if (block_of[k] == block_of[k - 1]) EXPECT_EQ(d, 0.0) << "k " << k;
      else EXPECT_GT(d, 1e-8) << "moves at a block start, k " << k;
    }
    expect_plan_feasible(s, nmpc.solution(), u_prev, 1e-7);
  }
}

TEST(Nmpc, StepDoesNotAllocate) {
  Paper p;
  for (const bool play : {false, true})
  for (const NmpcQpFormulation formulation : {NmpcQpFormulation::condensed, NmpcQpFormulation::sparse}) {
    if (play && formulation == NmpcQpFormulation::sparse) continue;  // the play needs the condensed QP
    for (const NmpcMethod method : {NmpcMethod::sqp, NmpcMethod::rti}) {
      NmpcSettings s = p.settings();
      s.method = method;
      s.qp_formulation = formulation;
      // II-naive: the backlash in the prediction (play state set each step).
      s.prediction_backlash = play;
      s.prediction_backlash_half_width_rad = Vec3(deg2rad(1), deg2rad(2), deg2rad(2));
      const Reference ref = step_reference(Vec3(0, -1, -3));
      Nmpc nmpc;
      g_mallocs = 0;
      g_count_mallocs = true;
      nmpc.setup(p.vehicle, s, &ref);
      g_count_mallocs = false;
      EXPECT_GT(g_mallocs.load(), 0);  // the counter works: setup allocates
      nmpc::Prediction pred;
      pred.model = &p.model;
      pred.mp = p.model.mass_properties(p.model.fuel_for_mass(p.mass));
      State x = p.model.hover_state(p.mass);
      Input u = hover_input(p.model, p.mass);
      for (int k = 0; k < 6; ++k) {
        Input un;
        g_mallocs = 0;
        g_count_mallocs = true;
        nmpc.set_play(Vec3(0.001 * k, -0.002, 0.0));
        nmpc.step(0.1 * k, x, u, p.mass, un);
        if (method == NmpcMethod::rti) nmpc.prepare(0.1 * (k + 1), p.mass);
        g_count_mallocs = false;
        EXPECT_EQ(g_mallocs.load(), 0) << to_string(method) << " " << to_string(formulation) << " play " << play
                                       << " step " << k;
        EXPECT_TRUE(is_optimized(nmpc.info().status));
        u = un;
        State xn;
        pred.simulate(x, u, xn);
        x = xn;
      }
      // The failure path allocates nothing either.
      State bad = x;
      bad(ix::vel) = NAN;
      Input un;
      g_mallocs = 0;
      g_count_mallocs = true;
      nmpc.step(1.0, bad, u, p.mass, un);
      g_count_mallocs = false;
      EXPECT_EQ(g_mallocs.load(), 0);
    }
  }
}

// Closed loop on the prediction model (same RK4): from hover at the origin to
// a step reference [0, -1, -3]; settles within 10 s to 5 cm and stays.
// Table 1's horizon (8 x 0.1 s) is too short for that with Table 1's weights:
// the lateral (east) error is still 0.34 m at 10 s (slow but monotone). The
// test therefore predicts 16 samples (blocks [4, 2], the second held to the end).
void closed_loop(NmpcMethod method, double t_end, double settle_by_s) {
  Paper p;
  NmpcSettings s = p.settings();
  s.method = method;
  s.horizon = 16;
  const Vec3 target(0, -1, -3);
  const Reference ref = step_reference(target);
  Nmpc nmpc;
  nmpc.setup(p.vehicle, s, &ref);
  nmpc::Prediction plant;
  plant.model = &p.model;
  plant.mp = p.model.mass_properties(p.model.fuel_for_mass(p.mass));
  State x = p.model.hover_state(p.mass);
  Input u = hover_input(p.model, p.mass);
  double last_outside_s = 0;
  const int steps = static_cast<int>(std::lround(t_end / s.sample_time_s));
  for (int k = 0; k < steps; ++k) {
    const double t = k * s.sample_time_s;
    if ((x.segment<3>(ix::pos) - target).norm() >= 0.05) last_outside_s = t;
    Input un;
    const NmpcStatus st = nmpc.step(t, x, u, p.mass, un);
    ASSERT_TRUE(is_optimized(st)) << "t " << t << " " << to_string(st);
    ASSERT_TRUE(un.allFinite());
    for (int i = 0; i < 3; ++i) {
      EXPECT_LE(std::abs(un(i)), s.gimbal_abs_max_rad(i));
      EXPECT_LE(std::abs(un(i) - u(i)), s.gimbal_rate_abs_max_rad_s(i) * s.sample_time_s + 1e-9);
    }
    EXPECT_GE(un(3), s.throttle_min);
    EXPECT_LE(un(3), s.throttle_max);
    const double slack = nmpc.info().slack;
    u = un;
    State xn;
    plant.simulate(x, u, xn);
    x = xn;
    // The new state is the plan's x_1: its soft-bound violation is covered by the slack.
    const Output y = VehicleModel::output(x);
    double viol = 0;
    for (int i = 0; i < 3; ++i) viol = std::max(viol, std::abs(y(i)) - s.omega_abs_max_rad_s(i));
    viol = std::max(viol, y(5) - s.position_down_max_m);
    for (int i = 0; i < 2; ++i) viol = std::max(viol, std::abs(y(6 + i)) - s.velocity_horizontal_abs_max_m_s(i));
    EXPECT_LE(viol, slack + 1e-6) << "t " << t;
  }
  if (t_end <= settle_by_s) return;  // a short run checks bounds and slack only
  EXPECT_LE(last_outside_s, settle_by_s) << to_string(method);
  EXPECT_LT((x.segment<3>(ix::pos) - target).norm(), 0.05);
}

#ifdef NDEBUG
constexpr double kSqpClosedLoopEnd_s = 12.0;
#else
constexpr double kSqpClosedLoopEnd_s = 3.0;  // Debug/ASan builds: ~50x slower; the RTI loop runs in full
#endif
TEST(Nmpc, ClosedLoopOnPredictionModelSettlesSqp) { closed_loop(NmpcMethod::sqp, kSqpClosedLoopEnd_s, 10.0); }
TEST(Nmpc, ClosedLoopOnPredictionModelSettlesRti) { closed_loop(NmpcMethod::rti, 12.0, 10.0); }

TEST(Nmpc, GarbageStateGivesSafeCommand) {
  Paper p;
  const NmpcSettings s = p.settings();
  const Reference ref = step_reference(Vec3(0, -1, -3));
  const Input u_prev = hover_input(p.model, p.mass);
  State bad = p.model.hover_state(p.mass);
  bad(ix::omega + 1) = NAN;
  auto expect_safe = [&](const Input& u) {
    ASSERT_TRUE(u.allFinite());
    for (int i = 0; i < 3; ++i) EXPECT_LE(std::abs(u(i)), s.gimbal_abs_max_rad(i));
    EXPECT_GE(u(3), s.throttle_min);
    EXPECT_LE(u(3), s.throttle_max);
  };
  {  // cold: hover trim
    Nmpc nmpc;
    nmpc.setup(p.vehicle, s, &ref);
    Input u;
    EXPECT_EQ(nmpc.step(0.0, bad, u_prev, p.mass, u), NmpcStatus::invalid_input);
    EXPECT_FALSE(is_optimized(nmpc.info().status));
    EXPECT_EQ(nmpc.info().command_source, NmpcCommandSource::hover_trim);
    expect_safe(u);
    EXPECT_NEAR(u(3), p.model.hover_trim(p.mass).throttle_ratio, 1e-12);
    // NaN mass and NaN u_prev as well.
    Input u_nan = u_prev;
    u_nan(1) = NAN;
    EXPECT_EQ(nmpc.step(0.0, p.model.hover_state(p.mass), u_nan, NAN, u), NmpcStatus::invalid_input);
    expect_safe(u);
  }
  {  // warm: the shifted previous plan
    Nmpc nmpc;
    nmpc.setup(p.vehicle, s, &ref);
    Input u;
    const State x0 = p.model.hover_state(p.mass);
    ASSERT_TRUE(is_optimized(nmpc.step(0.0, x0, u_prev, p.mass, u)));
    const Input planned_next = nmpc.solution().u.col(1);
    Input uf;
    EXPECT_EQ(nmpc.step(0.1, bad, u, p.mass, uf), NmpcStatus::invalid_input);
    EXPECT_EQ(nmpc.info().command_source, NmpcCommandSource::shifted_plan);
    expect_safe(uf);
    EXPECT_LT((uf - planned_next).cwiseAbs().maxCoeff(), 1e-12);
    // An infinite position: same; then a valid state recovers.
    State inf_state = x0;
    inf_state(ix::pos) = INFINITY;
    EXPECT_EQ(nmpc.step(0.2, inf_state, uf, p.mass, u), NmpcStatus::invalid_input);
    expect_safe(u);
    EXPECT_TRUE(is_optimized(nmpc.step(0.3, x0, u, p.mass, uf)));
  }
  {  // not set up
    Nmpc nmpc;
    Input u;
    EXPECT_EQ(nmpc.step(0.0, bad, u_prev, p.mass, u), NmpcStatus::not_setup);
    EXPECT_TRUE(u.allFinite());
  }
}

TEST(NmpcCApi, SetupStepCleanupAndMisuse) {
  const std::string vj = vtvl_test::read_json(vtvl_test::paper_file("vehicle.json")).dump();
  const std::string cj = vtvl_test::read_json(vtvl_test::paper_file("controller.json")).dump();
  const std::string sj = vtvl_test::read_json(vtvl_test::paper_file("scenario.json")).dump();
  vtvl_nmpc_settings s;
  ASSERT_EQ(vtvl_nmpc_settings_from_file(cj.c_str(), &s), VTVL_OK);
  EXPECT_EQ(s.size, sizeof(vtvl_nmpc_settings));
  EXPECT_EQ(s.max_solve_time_s, 0.05);  // the cap the file does not set: the one meaning, a cap
  {  // Table 1's defaults and the paper's file agree on the solver.
    vtvl_nmpc_settings d;
    vtvl_nmpc_default_settings(&d);
    EXPECT_EQ(d.method, s.method);
    EXPECT_EQ(d.max_sqp_iterations, s.max_sqp_iterations);
    EXPECT_EQ(d.rk4_substeps, s.rk4_substeps);
  }
  s.max_solve_time_s = 0;
  s.max_sqp_iterations = 50;  // a cold start into the 3 m/s climb ramp of the paper's reference
  vtvl_nmpc_workspace* h = nullptr;
  ASSERT_EQ(vtvl_nmpc_setup(vj.c_str(), cj.c_str(), sj.c_str(), &s, &h), VTVL_OK) << vtvl_last_error_message();
  ASSERT_NE(h, nullptr);
  Paper p;
  const State x0 = p.model.hover_state(p.mass);
  const Input up = hover_input(p.model, p.mass);
  double u[4] = {NAN, NAN, NAN, NAN};
  vtvl_nmpc_info info;
  ASSERT_EQ(vtvl_nmpc_step(h, 0.0, x0.data(), up.data(), p.mass, u, &info), VTVL_OK);
  EXPECT_EQ(info.status, VTVL_NMPC_SOLVED);
  EXPECT_LE(info.kkt_residual, 1e-6);
  EXPECT_STREQ(vtvl_nmpc_status_string(info.status), "solved");
  std::printf("C API cold step on the paper's scenario: %d SQP iterations, %d QP iterations\n", info.sqp_iterations, info.qp_iterations);
  // The same step in C++ gives the same command.
  const ScenarioParams sc = load_scenario_file(vtvl_test::paper_file("scenario.json"));
  NmpcSettings ns = p.settings();
  ns.max_sqp_iterations = 50;
  Nmpc n;
  n.setup(p.vehicle, ns, &sc.reference);
  Input uc;
  n.step(0.0, x0, up, p.mass, uc);
  for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(u[i], uc(i));
  {  // The sparse QP formulation through the C API: the same converged step (both to the KKT tolerance).
    vtvl_nmpc_settings ss = s;
    ss.qp_formulation = VTVL_NMPC_QP_SPARSE;
    ss.tolerance = 1e-9;
    vtvl_nmpc_settings sc2 = s;
    sc2.qp_formulation = VTVL_NMPC_QP_CONDENSED;
    sc2.tolerance = 1e-9;
    vtvl_nmpc_workspace *hs = nullptr, *hc = nullptr;
    ASSERT_EQ(vtvl_nmpc_setup(vj.c_str(), cj.c_str(), sj.c_str(), &ss, &hs), VTVL_OK) << vtvl_last_error_message();
    ASSERT_EQ(vtvl_nmpc_setup(vj.c_str(), cj.c_str(), sj.c_str(), &sc2, &hc), VTVL_OK) << vtvl_last_error_message();
    double us[4], ucd[4];
    vtvl_nmpc_info is, ic;
    ASSERT_EQ(vtvl_nmpc_step(hs, 0.0, x0.data(), up.data(), p.mass, us, &is), VTVL_OK);
    ASSERT_EQ(vtvl_nmpc_step(hc, 0.0, x0.data(), up.data(), p.mass, ucd, &ic), VTVL_OK);
    EXPECT_EQ(is.status, VTVL_NMPC_SOLVED);
    EXPECT_EQ(ic.status, VTVL_NMPC_SOLVED);
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(us[i], ucd[i], 1e-6) << "input " << i;
    // ... and each is bit for bit the C++ controller with that formulation: the field takes effect.
    for (const NmpcQpFormulation f : {NmpcQpFormulation::sparse, NmpcQpFormulation::condensed}) {
      NmpcSettings nf = ns;
      nf.qp_formulation = f;
      nf.tolerance = 1e-9;
      Nmpc nn;
      nn.setup(p.vehicle, nf, &sc.reference);
      Input uf;
      nn.step(0.0, x0, up, p.mass, uf);
      const double* want = f == NmpcQpFormulation::sparse ? us : ucd;
      for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(want[i], uf(i)) << to_string(f) << " input " << i;
      EXPECT_EQ(nn.info().qp_iterations, f == NmpcQpFormulation::sparse ? is.qp_iterations : ic.qp_iterations);
    }
    vtvl_nmpc_cleanup(hs);
    vtvl_nmpc_cleanup(hc);
    const int unknown_formulation = 3;  // stored as a C caller would (no C++ enum of that value exists)
    std::memcpy(&ss.qp_formulation, &unknown_formulation, sizeof unknown_formulation);
    vtvl_nmpc_workspace* hb = nullptr;
    EXPECT_EQ(vtvl_nmpc_setup(vj.c_str(), cj.c_str(), sj.c_str(), &ss, &hb), VTVL_ERROR_INVALID_INPUT);
    EXPECT_NE(std::string(vtvl_last_error_message()).find("qp_formulation"), std::string::npos);
    EXPECT_EQ(hb, nullptr);
  }
  // Garbage state: OK call, failure status, safe finite command.
  State bad = x0;
  bad(0) = NAN;
  ASSERT_EQ(vtvl_nmpc_step(h, 0.1, bad.data(), up.data(), p.mass, u, &info), VTVL_OK);
  EXPECT_EQ(info.status, VTVL_NMPC_INVALID_INPUT);
  EXPECT_EQ(info.command_source, VTVL_NMPC_COMMAND_SHIFTED_PLAN);
  for (double v : u) EXPECT_TRUE(std::isfinite(v));
  // Misuse.
  EXPECT_EQ(vtvl_nmpc_step(nullptr, 0.0, x0.data(), up.data(), p.mass, u, &info), VTVL_ERROR_NULL_ARGUMENT);
  EXPECT_EQ(vtvl_nmpc_step(h, 0.0, nullptr, up.data(), p.mass, u, &info), VTVL_ERROR_NULL_ARGUMENT);
  EXPECT_EQ(vtvl_nmpc_cleanup(h), VTVL_OK);
  vtvl_nmpc_workspace* h2 = nullptr;
  EXPECT_EQ(vtvl_nmpc_setup("{not json", cj.c_str(), nullptr, nullptr, &h2), VTVL_ERROR_INVALID_INPUT);
  EXPECT_EQ(h2, nullptr);
  EXPECT_GT(std::string(vtvl_last_error_message()).size(), 0u);
  EXPECT_EQ(vtvl_nmpc_setup(vj.c_str(), nullptr, nullptr, nullptr, &h2), VTVL_ERROR_NULL_ARGUMENT);
  s.rk4_substeps = 2;  // too coarse for the 10 Hz servo
  EXPECT_EQ(vtvl_nmpc_setup(vj.c_str(), cj.c_str(), nullptr, &s, &h2), VTVL_ERROR_INVALID_INPUT);
  EXPECT_NE(std::string(vtvl_last_error_message()).find("rk4_substeps"), std::string::npos);
  ASSERT_EQ(vtvl_nmpc_setup(vj.c_str(), cj.c_str(), nullptr, nullptr, &h2), VTVL_OK);
  EXPECT_EQ(vtvl_nmpc_step(h2, 0.0, x0.data(), up.data(), p.mass, u, &info), VTVL_ERROR_NO_REFERENCE);
  vtvl_nmpc_cleanup(h2);
  EXPECT_STREQ(vtvl_error_string(VTVL_ERROR_NOT_SETUP), "not set up");
  EXPECT_EQ(vtvl_nmpc_cleanup(nullptr), VTVL_OK);
}

}  // namespace
