// NMPC step time on the paper's problem (Table 1): full SQP and RTI steps,
// replayed along a closed-loop run on the prediction model (warm starts as in
// flight). Prints median and p99 per step; never fails on time.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <vector>

#include "control/nmpc_prediction.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/model.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/scenario.hpp"

namespace {

using namespace vtvl;

struct Recorded {
  std::vector<double> t;
  std::vector<State> x;
  std::vector<Input> u_prev;
};

struct PaperProblem {
  VehicleParams vehicle = load_vehicle_file(std::string(VTVL_SOURCE_DIR) + "/jobs/paper/vehicle.json");
  ControllerParams controller = load_controller_file(std::string(VTVL_SOURCE_DIR) + "/jobs/paper/controller.json");
  ScenarioParams scenario = load_scenario_file(std::string(VTVL_SOURCE_DIR) + "/jobs/paper/scenario.json");
  VehicleModel model{vehicle, kStandardGravity, false};
  double mass = model.mass_properties(vehicle.fuel_initial_kg).mass_kg;
  Recorded run;

  NmpcSettings settings(NmpcMethod m, NmpcQpFormulation f = NmpcQpFormulation::condensed) const {
    NmpcSettings s = nmpc_settings(controller.nmpc);
    s.method = m;
    s.qp_formulation = f;
    s.max_solve_time_s = 0;
    return s;
  }

  // States of a closed loop (SQP, paper settings) on the prediction model over the first 20 s.
  PaperProblem() {
    Nmpc n;
    n.setup(vehicle, settings(NmpcMethod::sqp), &scenario.reference);
    nmpc::Prediction plant;
    plant.model = &model;
    plant.mp = model.mass_properties(model.fuel_for_mass(mass));
    State x = model.hover_state(mass);
    Input u(0, 0, 0, model.hover_trim(mass).throttle_ratio);
    for (int k = 0; k < 200; ++k) {
      const double t = 0.1 * k;
      run.t.push_back(t);
      run.x.push_back(x);
      run.u_prev.push_back(u);
      Input un;
      n.step(t, x, u, mass, un);
      u = un;
      State xn;
      plant.simulate(x, u, xn);
      x = xn;
    }
  }
};

const PaperProblem& problem() {
  static const PaperProblem p;
  return p;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5));
  return v[i];
}

void run_steps(benchmark::State& state, NmpcMethod method,
               NmpcQpFormulation formulation = NmpcQpFormulation::condensed) {
  const PaperProblem& p = problem();
  Nmpc n;
  n.setup(p.vehicle, p.settings(method, formulation), &p.scenario.reference);
  std::vector<double> times_us, prep_us, feedback_us;
  times_us.reserve(1 << 16);
  prep_us.reserve(1 << 16);
  feedback_us.reserve(1 << 16);
  long sqp_it = 0, qp_it = 0, optimized = 0, steps = 0, fallbacks = 0;
  size_t i = 0;
  for (auto _ : state) {
    if (i == p.run.x.size()) {  // replay again from a cold start (not timed)
      state.PauseTiming();
      i = 0;
      n.reset();
      state.ResumeTiming();
    }
    Input u;
    const auto t0 = std::chrono::steady_clock::now();
    n.step(p.run.t[i], p.run.x[i], p.run.u_prev[i], p.mass, u);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(u);
    if (i > 0) {  // the cold first step of each replay is not a flight step
      times_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      prep_us.push_back(1e6 * n.info().preparation_time_s);
      feedback_us.push_back(1e6 * n.info().feedback_time_s);
      sqp_it += n.info().sqp_iterations;
      qp_it += n.info().qp_iterations;
      fallbacks += n.info().qp_warm_fallbacks;
      optimized += is_optimized(n.info().status) ? 1 : 0;
      ++steps;
    }
    ++i;
  }
  if (steps == 0) return;
  state.counters["median_us"] = quantile(times_us, 0.5);
  state.counters["p99_us"] = quantile(times_us, 0.99);
  state.counters["prep_median_us"] = quantile(prep_us, 0.5);
  state.counters["feedback_median_us"] = quantile(feedback_us, 0.5);
  state.counters["sqp_it_per_step"] = static_cast<double>(sqp_it) / steps;
  state.counters["qp_it_per_step"] = static_cast<double>(qp_it) / steps;
  state.counters["optimized_fraction"] = static_cast<double>(optimized) / steps;
  state.counters["qp_warm_fallbacks"] = static_cast<double>(fallbacks);
  std::printf("%s (%s QP): %ld steps, median %.1f us, p99 %.1f us (linearisation median %.1f us, rest %.1f us), "
              "%.2f SQP it/step, %.1f QP it/step, %ld QP warm-start fallbacks\n",
              to_string(method), to_string(formulation), steps, quantile(times_us, 0.5), quantile(times_us, 0.99),
              quantile(prep_us, 0.5), quantile(feedback_us, 0.5), static_cast<double>(sqp_it) / steps,
              static_cast<double>(qp_it) / steps, fallbacks);
}

void BM_NmpcSqpStep(benchmark::State& state) { run_steps(state, NmpcMethod::sqp); }
void BM_NmpcRtiStep(benchmark::State& state) { run_steps(state, NmpcMethod::rti); }
void BM_NmpcSqpStepSparseQp(benchmark::State& state) {
  run_steps(state, NmpcMethod::sqp, NmpcQpFormulation::sparse);
}
void BM_NmpcRtiStepSparseQp(benchmark::State& state) {
  run_steps(state, NmpcMethod::rti, NmpcQpFormulation::sparse);
}

// One linearisation of the 8 shooting intervals (RK4 + sensitivities), the
// part of a step that does not depend on the QP solver.
void BM_NmpcShootingSensitivities(benchmark::State& state) {
  const PaperProblem& p = problem();
  nmpc::Prediction pred;
  pred.model = &p.model;
  pred.mp = p.model.mass_properties(p.model.fuel_for_mass(p.mass));
  State xn;
  nmpc::Sens S;
  size_t i = 0;
  for (auto _ : state) {
    for (int k = 0; k < 8; ++k) {
      pred.simulate_with_sensitivity(p.run.x[i], p.run.u_prev[i], xn, S);
      benchmark::DoNotOptimize(S);
    }
    i = (i + 1) % p.run.x.size();
  }
}

BENCHMARK(BM_NmpcSqpStep)->Unit(benchmark::kMicrosecond)->Iterations(400);
BENCHMARK(BM_NmpcRtiStep)->Unit(benchmark::kMicrosecond)->Iterations(2000);
BENCHMARK(BM_NmpcSqpStepSparseQp)->Unit(benchmark::kMicrosecond)->Iterations(400);
BENCHMARK(BM_NmpcRtiStepSparseQp)->Unit(benchmark::kMicrosecond)->Iterations(2000);
BENCHMARK(BM_NmpcShootingSensitivities)->Unit(benchmark::kMicrosecond);

}  // namespace
