// The C++ side of the C API test (run_c_test.sh): ten seconds of the
// prediction model flown by vtvl::FlightSoftware, the loop of test_capi.c
// written against the C++ classes; writes every command (the motor command of
// each control instant, then each actuator command) as hex floats, one per line.
//   vtvl_capi_reference <dir with vehicle.json, controller.json, scenario.json> <out file>
#include <cstdio>
#include <exception>
#include <string>

#include "control/nmpc_prediction.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/flight_software.hpp"
#include "vtvl/model.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/scenario.hpp"
#include "vtvl/vehicle.hpp"

extern "C" {
#include "flight_loop.h"
}

using namespace vtvl;

namespace {

void write(std::FILE* f, const Input& u) {
  std::fprintf(f, "%a %a %a %a\n", u(0), u(1), u(2), u(3));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: vtvl_capi_reference <files dir> <out file>\n");
    return 2;
  }
  try {
    const std::string dir = argv[1];
    const VehicleParams vehicle = load_vehicle_file(dir + "/vehicle.json");
    const ControllerParams controller = load_controller_file(dir + "/controller.json");
    const ScenarioParams scenario = load_scenario_file(dir + "/scenario.json");
    // What vtvl_fsw_settings_from_file gives, with the wall-time cap off.
    FlightSoftwareConfig fc;
    fc.nmpc_method = to_string(nmpc_settings(controller.nmpc).method);
    fc.flight_test = scenario.landing.mode == "flight_test";
    fc.nmpc_max_solve_time_s = 0;
    FlightSoftware fsw;
    fsw.setup(vehicle, controller, scenario, fc);
    // vtvl_model_step: RK4 of the prediction model.
    const VehicleModel model(vehicle, controller.nmpc.prediction_gravity_m_s2, false);
    const double mass = model.mass_properties(vehicle.fuel_initial_kg).mass_kg;
    nmpc::Prediction pred;
    pred.model = &model;
    pred.mp = model.mass_properties(model.fuel_for_mass(mass));
    pred.sample_time_s = FLIGHT_IMU_DT;
    pred.substeps = controller.nmpc.rk4_substeps;

    State x = model.hover_state(mass);
    Input u0(0, 0, 0, model.hover_trim(mass).throttle_ratio);
    fsw.reset(x, u0);
    fsw.start_mission(0.0);
    std::FILE* f = std::fopen(argv[2], "w");
    if (!f) throw std::runtime_error(std::string("cannot write ") + argv[2]);
    vtvl_sensor_sample cs[6];
    SensorSample s[6];
    for (int k = 0; k < FLIGHT_STEPS; ++k) {
      const double t_k = k * (FLIGHT_TICKS_PER_STEP * FLIGHT_IMU_DT);
      fsw.step(t_k, t_k + FLIGHT_DELAY);
      write(f, fsw.pending_command());
      for (int i = 0; i < FLIGHT_TICKS_PER_STEP; ++i) {
        const int j = FLIGHT_TICKS_PER_STEP * k + i;
        const Input u = fsw.actuate(j * FLIGHT_IMU_DT);
        write(f, u);
        State xn;
        pred.simulate(x, u, xn);
        const int n = flight_samples(j + 1, x.data(), xn.data(), cs);
        for (int m = 0; m < n; ++m) {
          s[m].t_s = cs[m].t_s;
          s[m].kind = static_cast<SensorKind>(static_cast<int>(cs[m].kind));
          for (int v = 0; v < 7; ++v) s[m].v[v] = cs[m].v[v];
        }
        fsw.sense((j + 1) * FLIGHT_IMU_DT, s, static_cast<std::size_t>(n));
        x = xn;
      }
    }
    std::fclose(f);
    std::printf("C++ reference: %d control steps; at 10 s height %.3f m, phase %s\n", FLIGHT_STEPS, -x(ix::pos + 2),
                to_string(fsw.mission() ? fsw.mission()->phase() : MissionPhase::flight));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vtvl_capi_reference: %s\n", e.what());
    return 1;
  }
}
