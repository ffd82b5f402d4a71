// Benchmarks of the vehicle model and the plant: f, f with its AD Jacobians,
// a 60 s open-loop Dormand-Prince flight, a 60 s mismatch-plant run with wind
// and sensors. Figures only; nothing asserts on time.
#include <benchmark/benchmark.h>

#include "vtvl/model.hpp"
#include "vtvl/open_loop.hpp"
#include "vtvl/closed_loop.hpp"
#include "vtvl/plant.hpp"

using namespace vtvl;

namespace {
const VehicleParams& vehicle() {
  static const VehicleParams v = load_vehicle_file(std::string(VTVL_SOURCE_DIR) + "/jobs/paper/vehicle.json");
  return v;
}
const ScenarioParams& scenario() {
  static const ScenarioParams s = load_scenario_file(std::string(VTVL_SOURCE_DIR) + "/jobs/paper/scenario.json");
  return s;
}
State test_state(const VehicleModel& m) {
  State x = m.hover_state(4.6);
  x.segment<3>(ix::omega) << 0.01, -0.02, 0.03;
  x.segment<3>(ix::vel) << 0.3, -0.2, 0.1;
  x.segment<3>(ix::gimbal) << 0.01, 0.02, -0.03;
  return x;
}
}  // namespace

static void BM_ModelF(benchmark::State& st) {
  const VehicleModel m(vehicle());
  const MassProperties mp = m.mass_properties(0.4);
  const State x = test_state(m);
  Input u;
  u << 0.01, 0.02, 0.0, 0.85;
  State dx;
  for (auto _ : st) {
    m.derivative(x, u, mp, Environment{}, dx);
    benchmark::DoNotOptimize(dx.data());
  }
  st.SetItemsProcessed(st.iterations());
}
BENCHMARK(BM_ModelF);

static void BM_ModelFJacobian(benchmark::State& st) {
  const VehicleModel m(vehicle());
  const MassProperties mp = m.mass_properties(0.4);
  const State x = test_state(m);
  Input u;
  u << 0.01, 0.02, 0.0, 0.85;
  State dx;
  StateMatrix A;
  InputMatrix B;
  for (auto _ : st) {
    m.jacobians(x, u, mp, Environment{}, dx, A, B);
    benchmark::DoNotOptimize(A.data());
  }
  st.SetItemsProcessed(st.iterations());
}
BENCHMARK(BM_ModelFJacobian);

static void BM_OpenLoop60sDp54(benchmark::State& st) {
  const VehicleModel m(vehicle());
  VecX x0(kNxFuel);
  x0 << m.hover_state(m.mass_properties(0.5).mass_kg), 0.5;
  Input u = Input::Zero();
  u(iu::throttle) = m.hover_trim(m.mass_properties(0.5).mass_kg).throttle_ratio;
  // A gimbal doublet every 10 s, held between 10 Hz command instants.
  std::vector<double> t;
  std::vector<Input> cmd;
  for (int k = 0; k < 600; ++k) {
    t.push_back(k * 0.1);
    Input c = u;
    const int ph = k % 100;
    c(iu::gimbal + 1) = ph < 5 ? 0.005 : ph < 10 ? -0.005 : 0.0;
    cmd.push_back(c);
  }
  OpenLoopSettings s;
  s.rtol = 1e-4;
  s.atol = 1e-7;
  s.output_dt_s = 0.1;
  for (auto _ : st) {
    auto r = simulate_open_loop(m, x0, t, cmd, 60.0, s);
    benchmark::DoNotOptimize(r.states.back().data());
  }
}
BENCHMARK(BM_OpenLoop60sDp54)->Unit(benchmark::kMillisecond);

static void BM_MismatchPlant60s(benchmark::State& st) {
  const PlantConfig c = make_plant_config(vehicle(), "mismatch");
  for (auto _ : st) {
    Plant p(vehicle(), scenario(), c, 1);
    std::vector<SensorSample> out;
    out.reserve(20000);
    Input u = Input::Zero();
    u(iu::throttle) = p.state()(px::cmd + 3);
    for (int k = 0; k < 600; ++k) {
      const int ph = k % 100;
      u(iu::gimbal + 1) = ph < 5 ? 0.005 : ph < 10 ? -0.005 : 0.0;
      p.step((k + 1) * 0.1, u, out);
    }
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_MismatchPlant60s)->Unit(benchmark::kMillisecond);

// The representative figure: the plant replaying the commands of a real
// 60 s closed-loop flight (PID+FF baseline, recorded once), so the vehicle
// flies the paper's hop instead of tipping over on the ground.
static void BM_MismatchPlant60sFlightReplay(benchmark::State& st) {
  static const ClosedLoopResult flight = [] {
    const ControllerParams c = load_controller_file(std::string(VTVL_SOURCE_DIR) + "/jobs/paper/controller.json");
    ClosedLoopConfig cfg;
    cfg.controller = "pid";
    cfg.estimator = "truth";
    cfg.plant = make_plant_config(vehicle(), "mismatch");
    cfg.keep_sensors = true;
    return run_closed_loop(vehicle(), c, scenario(), cfg, 1);
  }();
  PlantConfig c = make_plant_config(vehicle(), "mismatch");
  c.cg_offset_m = flight.metrics.cg_offset_m;
  for (auto _ : st) {
    Plant p(vehicle(), scenario(), c, 1);
    std::vector<SensorSample> out;
    out.reserve(20000);
    size_t k = 0;
    for (int step = 1; step <= 600; ++step) {
      const double t_end = step * 0.1;
      while (p.time_s() < t_end - 1e-12) {
        while (k + 1 < flight.commands.size() && flight.command_times_s[k + 1] <= p.time_s() + 1e-12) ++k;
        double t_to = t_end;
        if (k + 1 < flight.commands.size()) t_to = std::min(t_to, flight.command_times_s[k + 1]);
        p.step(t_to, flight.commands[k], out);
      }
    }
    benchmark::DoNotOptimize(out.data());
    st.counters["steps"] = static_cast<double>(p.integrator_stats().steps_accepted);
  }
}
BENCHMARK(BM_MismatchPlant60sFlightReplay)->Unit(benchmark::kMillisecond);

