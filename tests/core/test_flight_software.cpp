// Tests of the flight software as a component and behind the C API: no heap
// allocation in any step (the C++ component flying the high-fidelity plant;
// each C handle - NMPC RTI split, EKF, observer, backlash inverse, mission,
// the composed vtvl_fsw - flying the prediction model), the C handles against
// the composed one (the EKF handle fed what vtvl_fsw's EKF saw gives its
// estimate bit for bit), and misuse at the boundary (codes and messages).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "test_support.hpp"
#include "vtvl/closed_loop.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/flight_software.hpp"
#include "vtvl/mission.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/vtvl.h"

extern "C" {
#include "../capi/flight_loop.h"
}

namespace {

using namespace vtvl;
using vtvl_test::mallocs_of;

std::string text(const std::string& name) { return vtvl_test::read_json(vtvl_test::paper_file(name)).dump(); }

// The C++ component flying the high-fidelity plant (sensor noise, backlash,
// ground contact; the controller file's backlash inverse on): 4 s from the pad.
TEST(FlightSoftware, StepsAllocateNothingOnThePlant) {
  const VehicleParams vehicle = vtvl_test::paper_vehicle();
  const ControllerParams controller = load_controller_file(vtvl_test::paper_file("controller.json"));
  ASSERT_TRUE(controller.compensation.gimbal_backlash_inverse);
  const ScenarioParams scenario = vtvl_test::calm_scenario();
  for (const char* method : {"sqp", "rti"}) {
    FlightSoftwareConfig fc;
    fc.nmpc_method = method;
    fc.nmpc_max_solve_time_s = 0;
    FlightSoftware fsw;
    EXPECT_GT(mallocs_of([&] { fsw.setup(vehicle, controller, scenario, fc); }), 0);  // the counter works
    PlantConfig pc;
    pc.rtol = scenario.simulation.relative_tolerance;
    pc.atol = scenario.simulation.absolute_tolerance;
    Plant plant(vehicle, scenario, pc, 3);
    const PlantTruth tr = plant.truth();
    State x0;
    x0 << tr.q_body_to_ned, tr.omega_body_rad_s, tr.position_ned_m, tr.velocity_ned_m_s, tr.thrust_axis_rad,
        tr.gimbal_rate_rad_s, tr.throttle_state, tr.throttle_state_rate;
    Input u0 = Input::Zero();
    u0(iu::throttle) = plant.state()(px::cmd + 3);
    long counted = 0;
    counted += mallocs_of([&] {
      fsw.reset(x0, u0);
      fsw.start_mission(0.0);
    });
    std::vector<SensorSample> samples;
    samples.reserve(4096);
    int nmpc_steps = 0;
    for (int k = 0; k < 40; ++k) {
      const double t_k = 0.1 * k;
      counted += mallocs_of([&] { fsw.step(t_k, t_k + 0.01); });
      nmpc_steps += fsw.nmpc_stepped() && is_optimized(fsw.nmpc()->info().status);
      for (int i = 0; i < 10; ++i) {  // actuators and sensors at 100 Hz
        const double t = t_k + 0.01 * i;
        bool engine_on = true;
        Input u;
        counted += mallocs_of([&] {
          engine_on = fsw.engine_on();
          u = fsw.actuate(t);
        });
        samples.clear();
        ASSERT_EQ(plant.step(t + 0.01, PlantCommand{u, engine_on}, samples), IntegratorStatus::ok);
        counted += mallocs_of([&] { fsw.sense(plant.time_s(), samples.data(), samples.size()); });
      }
    }
    EXPECT_EQ(counted, 0) << method;
    EXPECT_GE(nmpc_steps, 39) << method;
    // It flew: off the pad under the mission (lift-off detected from the sensors) toward the 1 m hover.
    EXPECT_EQ(fsw.mission()->phase(), MissionPhase::flight) << method;
    EXPECT_LT(plant.truth().position_ned_m(2), -0.5) << method;
    EXPECT_NE(fsw.pending_command()(0), fsw.controller_command()(0)) << "the backlash inverse acts";
  }
}

// Every C handle's step, counted, on the prediction model flown by vtvl_fsw;
// the EKF handle fed the samples and commands vtvl_fsw's EKF saw gives the same estimate.
TEST(FlightSoftwareCApi, HandlesAllocateNothingAndAgreeWithTheComposition) {
  const std::string vj = text("vehicle.json"), cj = text("controller.json"), sj = text("scenario.json");
  vtvl_fsw_settings fs;
  ASSERT_EQ(vtvl_fsw_settings_from_file(cj.c_str(), sj.c_str(), &fs), VTVL_OK);
  fs.max_solve_time_s = 0;
  vtvl_nmpc_settings ns;
  ASSERT_EQ(vtvl_nmpc_settings_from_file(cj.c_str(), &ns), VTVL_OK);
  ns.method = VTVL_NMPC_METHOD_RTI;
  ns.max_solve_time_s = 0;
  vtvl_ekf_settings es;
  ASSERT_EQ(vtvl_ekf_settings_from_file(cj.c_str(), &es), VTVL_OK);
  vtvl_observer_settings os;
  vtvl_observer_default_settings(&os);
  vtvl_backlash_inverse_settings bs;
  ASSERT_EQ(vtvl_backlash_inverse_settings_from_file(vj.c_str(), cj.c_str(), &bs), VTVL_OK);
  vtvl_fsw_workspace* fsw = nullptr;
  vtvl_model_workspace* model = nullptr;
  vtvl_nmpc_workspace* nmpc = nullptr;
  vtvl_ekf_workspace* ekf = nullptr;
  vtvl_observer_workspace* obs = nullptr;
  vtvl_backlash_inverse_workspace* inv = nullptr;
  vtvl_mission_workspace* mis = nullptr;
  ASSERT_EQ(vtvl_fsw_setup(vj.c_str(), cj.c_str(), sj.c_str(), &fs, &fsw), VTVL_OK) << vtvl_last_error_message();
  ASSERT_EQ(vtvl_model_setup(vj.c_str(), cj.c_str(), &model), VTVL_OK);
  ASSERT_EQ(vtvl_nmpc_setup(vj.c_str(), cj.c_str(), sj.c_str(), &ns, &nmpc), VTVL_OK) << vtvl_last_error_message();
  ASSERT_EQ(vtvl_ekf_setup(vj.c_str(), &es, &ekf), VTVL_OK) << vtvl_last_error_message();
  ASSERT_EQ(vtvl_observer_setup(vj.c_str(), cj.c_str(), &os, &obs), VTVL_OK);
  ASSERT_EQ(vtvl_backlash_inverse_setup(&bs, &inv), VTVL_OK);
  ASSERT_EQ(vtvl_mission_setup(vj.c_str(), cj.c_str(), sj.c_str(), 64, &mis), VTVL_OK);

  double mass, x[VTVL_NX], xn[VTVL_NX], u0[VTVL_NU], u[VTVL_NU];
  ASSERT_EQ(vtvl_model_initial_mass(model, &mass), VTVL_OK);
  ASSERT_EQ(vtvl_model_hover(model, mass, x, u0), VTVL_OK);
  std::map<std::string, long> counts;
  auto count = [&](const char* name, auto&& call) {
    vtvl_error e = VTVL_OK;
    counts[name] += mallocs_of([&] { e = call(); });
    EXPECT_EQ(e, VTVL_OK) << name << ": " << vtvl_last_error_message();
  };
  count("vtvl_fsw_reset", [&] { return vtvl_fsw_reset(fsw, x, u0); });
  count("vtvl_ekf_reset", [&] { return vtvl_ekf_reset(ekf, 0.0, x, -1); });
  count("vtvl_backlash_inverse_reset", [&] { return vtvl_backlash_inverse_reset(inv, u0); });
  count("vtvl_mission_start", [&] { return vtvl_mission_start(mis, 0.0); });
  std::vector<vtvl_sensor_sample> since;  // the samples since the last control instant (the EKF handle's)
  since.reserve(256);
  vtvl_ekf_command cmds[2] = {{0.0, {u0[0], u0[1], u0[2], u0[3]}}, {0.0, {0, 0, 0, 0}}};
  double x_prev[VTVL_NX], u_nmpc[VTVL_NU], u_motor[VTVL_NU], f[3], m[3];
  std::memcpy(x_prev, x, sizeof x);
  std::memcpy(u_nmpc, u0, sizeof u0);
  vtvl_fsw_output out;
  int identical = 0;
  for (int k = 0; k < 30; ++k) {
    const double t_k = 0.1 * k;
    if (k > 0) {  // the EKF handle: the interval's samples, the commands vtvl_fsw applied over it
      vtvl_ekf_info info;
      count("vtvl_ekf_update", [&] {
        return vtvl_ekf_update(ekf, t_k, since.data(), static_cast<int>(since.size()), cmds, 2, &info);
      });
      EXPECT_EQ(info.status, 0);
    }
    since.clear();
    count("vtvl_fsw_step", [&] { return vtvl_fsw_step(fsw, t_k, t_k + FLIGHT_DELAY, &out); });
    double x_ekf[VTVL_NX], play[3], ekf_mass;
    count("vtvl_ekf_state", [&] { return vtvl_ekf_state(ekf, x_ekf, play, &ekf_mass); });
    identical += std::memcmp(x_ekf, out.x_est, sizeof x_ekf) == 0;
    // The other handles on the same estimates: observer, NMPC RTI split, inverse, mission.
    if (k > 0)
      count("vtvl_observer_update", [&] {
        return vtvl_observer_update(obs, t_k - 0.1, x_prev, u_nmpc, t_k - 0.1 + FLIGHT_DELAY, u_nmpc, t_k, out.x_est,
                                    out.mass_kg, 1);
      });
    count("vtvl_observer_estimate", [&] { return vtvl_observer_estimate(obs, f, m); });
    count("vtvl_nmpc_set_disturbance", [&] { return vtvl_nmpc_set_disturbance(nmpc, f, m); });
    vtvl_nmpc_info ni;
    count("vtvl_nmpc_feedback", [&] { return vtvl_nmpc_feedback(nmpc, out.x_est, u_nmpc, u_nmpc, &ni); });
    EXPECT_EQ(ni.status, VTVL_NMPC_RTI_STEP) << "step " << k;
    count("vtvl_nmpc_prepare", [&] { return vtvl_nmpc_prepare(nmpc, t_k + 0.1, out.mass_kg); });
    count("vtvl_backlash_inverse_apply", [&] { return vtvl_backlash_inverse_apply(inv, u_nmpc, u_motor); });
    count("vtvl_mission_on_control_instant", [&] { return vtvl_mission_on_control_instant(mis, t_k, out.x_est); });
    std::memcpy(x_prev, out.x_est, sizeof x_prev);
    cmds[0] = cmds[1];
    cmds[0].t_s = t_k;
    if (k == 0) std::memcpy(cmds[0].u, u0, sizeof u0);
    cmds[1].t_s = t_k + FLIGHT_DELAY;
    std::memcpy(cmds[1].u, out.u_motor, sizeof out.u_motor);
    for (int i = 0; i < FLIGHT_TICKS_PER_STEP; ++i) {
      const int j = FLIGHT_TICKS_PER_STEP * k + i;
      int engine_on = 0;
      count("vtvl_fsw_actuators", [&] { return vtvl_fsw_actuators(fsw, j * FLIGHT_IMU_DT, u, &engine_on); });
      count("vtvl_model_step", [&] { return vtvl_model_step(model, FLIGHT_IMU_DT, x, u, mass, xn); });
      vtvl_sensor_sample s[6];
      const int n = flight_samples(j + 1, x, xn, s);
      count("vtvl_fsw_sensors", [&] { return vtvl_fsw_sensors(fsw, (j + 1) * FLIGHT_IMU_DT, s, n); });
      count("vtvl_mission_on_samples", [&] { return vtvl_mission_on_samples(mis, s, n); });
      since.insert(since.end(), s, s + n);
      std::memcpy(x, xn, sizeof x);
    }
  }
  for (const auto& [name, c] : counts) EXPECT_EQ(c, 0) << name << " allocated";
  EXPECT_EQ(identical, 30) << "the EKF handle and vtvl_fsw's EKF on the same samples and commands";
  vtvl_mission_status ms;
  ASSERT_EQ(vtvl_mission_status_get(mis, &ms), VTVL_OK);
  EXPECT_EQ(ms.phase, VTVL_PHASE_FLIGHT);  // lift-off seen by the mission handle too
  EXPECT_EQ(out.phase, VTVL_PHASE_FLIGHT);
  EXPECT_LT(x[9], -0.5);
  vtvl_nmpc_dims d;
  ASSERT_EQ(vtvl_nmpc_dims_get(nmpc, &d), VTVL_OK);
  EXPECT_EQ(d.nx, VTVL_NX);
  EXPECT_EQ(d.horizon, 8);
  std::vector<double> plan_x(static_cast<size_t>(d.nx * (d.horizon + 1))), plan_u(static_cast<size_t>(d.nu * d.horizon));
  ASSERT_EQ(vtvl_nmpc_plan(nmpc, plan_x.data(), plan_u.data()), VTVL_OK);
  EXPECT_EQ(std::memcmp(plan_u.data(), u_nmpc, sizeof u_nmpc), 0) << "u_0 of the plan is the command";
  EXPECT_EQ(vtvl_fsw_cleanup(fsw), VTVL_OK);
  EXPECT_EQ(vtvl_model_cleanup(model), VTVL_OK);
  EXPECT_EQ(vtvl_nmpc_cleanup(nmpc), VTVL_OK);
  EXPECT_EQ(vtvl_ekf_cleanup(ekf), VTVL_OK);
  EXPECT_EQ(vtvl_observer_cleanup(obs), VTVL_OK);
  EXPECT_EQ(vtvl_backlash_inverse_cleanup(inv), VTVL_OK);
  EXPECT_EQ(vtvl_mission_cleanup(mis), VTVL_OK);
}

TEST(FlightSoftwareCApi, MisuseGivesCodesAndMessages) {
  const std::string vj = text("vehicle.json"), cj = text("controller.json"), sj = text("scenario.json");
  EXPECT_STREQ(vtvl_version(), "0.1.0");
  EXPECT_NE(vtvl_capabilities() & VTVL_CAP_FSW, 0u);
  vtvl_fsw_settings fs;
  ASSERT_EQ(vtvl_fsw_settings_from_file(cj.c_str(), sj.c_str(), &fs), VTVL_OK);
  EXPECT_EQ(fs.flight_test, 1);
  EXPECT_EQ(fs.max_solve_time_s, NmpcSettings{}.max_solve_time_s);
  vtvl_fsw_workspace* h = reinterpret_cast<vtvl_fsw_workspace*>(1);
  fs.size = sizeof(vtvl_fsw_settings) + 8;  // a caller compiled against another layout
  EXPECT_EQ(vtvl_fsw_setup(vj.c_str(), cj.c_str(), sj.c_str(), &fs, &h), VTVL_ERROR_SETTINGS_SIZE);
  EXPECT_EQ(h, nullptr);
  fs.size = sizeof(vtvl_fsw_settings);
  fs.sample_capacity = 8;
  ASSERT_EQ(vtvl_fsw_setup(vj.c_str(), cj.c_str(), sj.c_str(), &fs, &h), VTVL_OK);
  vtvl_sensor_sample s[9] = {};
  EXPECT_EQ(vtvl_fsw_sensors(h, 0.0, s, 1), VTVL_ERROR_NOT_SETUP);  // before reset
  EXPECT_NE(std::string(vtvl_last_error_message()).find("vtvl_fsw_reset"), std::string::npos);
  const VehicleModel model(vtvl_test::paper_vehicle(), kStandardGravity, false);
  const State x0 = model.hover_state(model.mass_properties(model.vehicle().fuel_initial_kg).mass_kg);
  const double u0[4] = {0, 0, 0, 0.6};
  ASSERT_EQ(vtvl_fsw_reset(h, x0.data(), u0), VTVL_OK);
  EXPECT_EQ(vtvl_fsw_sensors(h, 0.0, s, 9), VTVL_ERROR_CAPACITY);
  const int unknown_kind = 9;  // stored as a C caller would (no C++ enum of that value exists)
  std::memcpy(&s[0].kind, &unknown_kind, sizeof unknown_kind);
  EXPECT_EQ(vtvl_fsw_sensors(h, 0.0, s, 1), VTVL_ERROR_INVALID_INPUT);
  EXPECT_NE(std::string(vtvl_last_error_message()).find("kind"), std::string::npos);
  EXPECT_EQ(vtvl_fsw_sensors(h, 0.0, nullptr, 1), VTVL_ERROR_NULL_ARGUMENT);
  EXPECT_EQ(vtvl_fsw_step(nullptr, 0.0, 0.01, nullptr), VTVL_ERROR_NULL_ARGUMENT);
  EXPECT_EQ(vtvl_fsw_step(h, 0.0, 0.01, nullptr), VTVL_OK);
  EXPECT_EQ(vtvl_fsw_cleanup(h), VTVL_OK);
  // A bad file names its key; a bad setting its field.
  std::string bad = cj;
  bad.replace(bad.find("\"prediction_horizon\""), std::strlen("\"prediction_horizon\""), "\"prediction_horizon_x\"");
  vtvl_nmpc_settings ns;
  EXPECT_EQ(vtvl_nmpc_settings_from_file(bad.c_str(), &ns), VTVL_ERROR_INVALID_INPUT);
  EXPECT_NE(std::string(vtvl_last_error_message()).find("prediction_horizon"), std::string::npos);
  ASSERT_EQ(vtvl_nmpc_settings_from_file(cj.c_str(), &ns), VTVL_OK);
  ns.tolerance = -1;
  vtvl_nmpc_workspace* n = nullptr;
  EXPECT_EQ(vtvl_nmpc_setup(vj.c_str(), cj.c_str(), nullptr, &ns, &n), VTVL_ERROR_INVALID_INPUT);
  EXPECT_NE(std::string(vtvl_last_error_message()).find("tolerance"), std::string::npos);
  vtvl_backlash_inverse_settings bs;
  ASSERT_EQ(vtvl_backlash_inverse_settings_from_file(vj.c_str(), cj.c_str(), &bs), VTVL_OK);
  bs.dead_zone_rad = NAN;
  vtvl_backlash_inverse_workspace* inv = nullptr;
  EXPECT_EQ(vtvl_backlash_inverse_setup(&bs, &inv), VTVL_ERROR_INVALID_INPUT);
  EXPECT_NE(std::string(vtvl_last_error_message()).find("dead_zone_rad"), std::string::npos);
  vtvl_ekf_settings es;
  vtvl_ekf_default_settings(&es);
  es.size = 0;
  vtvl_ekf_workspace* e = nullptr;
  EXPECT_EQ(vtvl_ekf_setup(vj.c_str(), &es, &e), VTVL_ERROR_SETTINGS_SIZE);
  EXPECT_STREQ(vtvl_mission_phase_string(VTVL_PHASE_TERMINAL_DESCENT), "terminal descent");
  EXPECT_STREQ(vtvl_error_string(VTVL_ERROR_CAPACITY), "sample buffer full");
  // An exception inside a step is a code, not a crash: the model at a non-finite dt is refused up front.
  vtvl_model_workspace* mw = nullptr;
  ASSERT_EQ(vtvl_model_setup(vj.c_str(), cj.c_str(), &mw), VTVL_OK);
  double xn[VTVL_NX];
  EXPECT_EQ(vtvl_model_step(mw, NAN, x0.data(), u0, 3.0, xn), VTVL_ERROR_INVALID_INPUT);
  vtvl_model_cleanup(mw);
}

}  // namespace
