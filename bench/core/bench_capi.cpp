// The C API's step times (vtvl.h), on ten seconds of the prediction model
// flown by the flight-software handle (the loop of tests/capi/test_capi.c):
// the whole vtvl_fsw step, and beside it, on the same estimates and samples,
// a NMPC handle's SQP step and RTI feedback phase and an EKF handle's update.
// Per-step median and p99 from our own timer; never fails on time.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "vtvl/vtvl.h"

extern "C" {
#include "../../tests/capi/flight_loop.h"
}

namespace {

std::string slurp(const char* name) {
  std::ifstream f(std::string(VTVL_SOURCE_DIR) + "/jobs/paper/" + name);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5))];
}

enum class Item { fsw_step, nmpc_sqp, nmpc_rti_feedback, ekf_update };

struct Flight {
  std::string vj = slurp("vehicle.json"), cj = slurp("controller.json"), sj = slurp("scenario.json");
  vtvl_fsw_workspace* fsw = nullptr;
  vtvl_model_workspace* model = nullptr;
  vtvl_nmpc_workspace* sqp = nullptr;
  vtvl_nmpc_workspace* rti = nullptr;
  vtvl_ekf_workspace* ekf = nullptr;
  double mass = 0, x[VTVL_NX], u0[VTVL_NU], u_sqp[VTVL_NU], u_rti[VTVL_NU];
  vtvl_ekf_command cmds[2];
  std::vector<vtvl_sensor_sample> since;
  int k = 0;

  Flight() {
    vtvl_fsw_settings fs;
    vtvl_nmpc_settings ns;
    vtvl_ekf_settings es;
    vtvl_fsw_settings_from_file(cj.c_str(), sj.c_str(), &fs);
    fs.max_solve_time_s = 0;
    vtvl_nmpc_settings_from_file(cj.c_str(), &ns);
    ns.max_solve_time_s = 0;
    vtvl_ekf_settings_from_file(cj.c_str(), &es);
    vtvl_fsw_setup(vj.c_str(), cj.c_str(), sj.c_str(), &fs, &fsw);
    vtvl_model_setup(vj.c_str(), cj.c_str(), &model);
    ns.method = VTVL_NMPC_METHOD_SQP;
    vtvl_nmpc_setup(vj.c_str(), cj.c_str(), sj.c_str(), &ns, &sqp);
    ns.method = VTVL_NMPC_METHOD_RTI;
    vtvl_nmpc_setup(vj.c_str(), cj.c_str(), sj.c_str(), &ns, &rti);
    vtvl_ekf_setup(vj.c_str(), &es, &ekf);
    since.reserve(256);
    reset();
  }
  ~Flight() {
    vtvl_fsw_cleanup(fsw);
    vtvl_model_cleanup(model);
    vtvl_nmpc_cleanup(sqp);
    vtvl_nmpc_cleanup(rti);
    vtvl_ekf_cleanup(ekf);
  }
  void reset() {
    vtvl_model_initial_mass(model, &mass);
    vtvl_model_hover(model, mass, x, u0);
    vtvl_fsw_reset(fsw, x, u0);
    vtvl_ekf_reset(ekf, 0.0, x, -1);
    vtvl_nmpc_reset(sqp);
    vtvl_nmpc_reset(rti);
    std::memcpy(u_sqp, u0, sizeof u0);
    std::memcpy(u_rti, u0, sizeof u0);
    cmds[0].t_s = cmds[1].t_s = 0;
    std::memcpy(cmds[0].u, u0, sizeof u0);
    std::memcpy(cmds[1].u, u0, sizeof u0);
    since.clear();
    k = 0;
  }
  // One control step and its interval; returns the timed call's wall time [us].
  double step(Item item) {
    using clock = std::chrono::steady_clock;
    if (k == FLIGHT_STEPS) reset();
    const double t_k = k * (FLIGHT_TICKS_PER_STEP * FLIGHT_IMU_DT);
    double us = 0;
    auto t0 = clock::now();
    if (k > 0) {
      t0 = clock::now();
      vtvl_ekf_update(ekf, t_k, since.data(), static_cast<int>(since.size()), cmds, 2, nullptr);
      if (item == Item::ekf_update) us = std::chrono::duration<double, std::micro>(clock::now() - t0).count();
    }
    since.clear();
    vtvl_fsw_output out;
    t0 = clock::now();
    vtvl_fsw_step(fsw, t_k, t_k + FLIGHT_DELAY, &out);
    if (item == Item::fsw_step) us = std::chrono::duration<double, std::micro>(clock::now() - t0).count();
    if (item == Item::nmpc_sqp) {
      t0 = clock::now();
      vtvl_nmpc_step(sqp, t_k, out.x_est, u_sqp, out.mass_kg, u_sqp, nullptr);
      us = std::chrono::duration<double, std::micro>(clock::now() - t0).count();
    }
    if (item == Item::nmpc_rti_feedback) {
      if (k == 0) vtvl_nmpc_prepare(rti, t_k, out.mass_kg);
      t0 = clock::now();
      vtvl_nmpc_feedback(rti, out.x_est, u_rti, u_rti, nullptr);
      us = std::chrono::duration<double, std::micro>(clock::now() - t0).count();
      vtvl_nmpc_prepare(rti, t_k + 0.1, out.mass_kg);  // after sending the command, not timed
    }
    cmds[0] = cmds[1];
    cmds[0].t_s = t_k;
    cmds[1].t_s = t_k + FLIGHT_DELAY;
    std::memcpy(cmds[1].u, out.u_motor, sizeof out.u_motor);
    for (int i = 0; i < FLIGHT_TICKS_PER_STEP; ++i) {
      const int j = FLIGHT_TICKS_PER_STEP * k + i;
      double u[VTVL_NU], xn[VTVL_NX];
      vtvl_sensor_sample s[6];
      vtvl_fsw_actuators(fsw, j * FLIGHT_IMU_DT, u, nullptr);
      vtvl_model_step(model, FLIGHT_IMU_DT, x, u, mass, xn);
      const int n = flight_samples(j + 1, x, xn, s);
      vtvl_fsw_sensors(fsw, (j + 1) * FLIGHT_IMU_DT, s, n);
      since.insert(since.end(), s, s + n);
      std::memcpy(x, xn, sizeof x);
    }
    ++k;
    return us;
  }
};

void run(benchmark::State& state, Item item, const char* label) {
  Flight f;
  std::vector<double> us;
  us.reserve(1 << 14);
  for (auto _ : state) {
    const bool first = f.k == 0 || (item == Item::ekf_update && f.k == 1);  // cold steps of each replay
    const double t = f.step(item);
    if (!first) us.push_back(t);
  }
  if (us.empty()) return;
  state.counters["median_us"] = quantile(us, 0.5);
  state.counters["p99_us"] = quantile(us, 0.99);
  std::printf("C API %s: %zu steps, median %.1f us, p99 %.1f us\n", label, us.size(), quantile(us, 0.5),
              quantile(us, 0.99));
}

void BM_CApiNmpcSqpStep(benchmark::State& s) { run(s, Item::nmpc_sqp, "vtvl_nmpc_step (SQP)"); }
void BM_CApiNmpcRtiFeedback(benchmark::State& s) { run(s, Item::nmpc_rti_feedback, "vtvl_nmpc_feedback (RTI)"); }
void BM_CApiEkfUpdate(benchmark::State& s) { run(s, Item::ekf_update, "vtvl_ekf_update"); }
void BM_CApiFswStep(benchmark::State& s) { run(s, Item::fsw_step, "vtvl_fsw_step"); }

BENCHMARK(BM_CApiNmpcSqpStep)->Unit(benchmark::kMicrosecond)->Iterations(300);
BENCHMARK(BM_CApiNmpcRtiFeedback)->Unit(benchmark::kMicrosecond)->Iterations(300);
BENCHMARK(BM_CApiEkfUpdate)->Unit(benchmark::kMicrosecond)->Iterations(300);
BENCHMARK(BM_CApiFswStep)->Unit(benchmark::kMicrosecond)->Iterations(300);

}  // namespace
