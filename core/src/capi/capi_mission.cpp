// The C shim over the flight plan and the mission manager (vtvl.h, mission section).
#include <memory>

#include "capi/capi_common.hpp"
#include "vtvl/mission.hpp"

using vtvl::capi::fail;
using vtvl::capi::guarded;

struct vtvl_mission_workspace {
  vtvl::FlightPlan plan;
  std::unique_ptr<vtvl::MissionManager> mission;
  std::vector<vtvl::SensorSample> samples;  // capacity: sample_capacity
};

namespace {
using vtvl::MissionPhase;
static_assert(VTVL_PHASE_PAD == static_cast<int>(MissionPhase::pad));
static_assert(VTVL_PHASE_TAKEOFF == static_cast<int>(MissionPhase::takeoff));
static_assert(VTVL_PHASE_FLIGHT == static_cast<int>(MissionPhase::flight));
static_assert(VTVL_PHASE_TERMINAL_DESCENT == static_cast<int>(MissionPhase::terminal_descent));
static_assert(VTVL_PHASE_TOUCHDOWN == static_cast<int>(MissionPhase::touchdown));
static_assert(VTVL_PHASE_ENGINES_OFF == static_cast<int>(MissionPhase::engines_off));
static_assert(VTVL_PHASE_LANDED == static_cast<int>(MissionPhase::landed));
static_assert(VTVL_PHASE_ABORT == static_cast<int>(MissionPhase::abort));
}  // namespace

extern "C" {

vtvl_error vtvl_mission_setup(const char* vehicle_json, const char* controller_json, const char* scenario_json,
                              int sample_capacity, vtvl_mission_workspace** handle) {
  if (!handle) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  *handle = nullptr;
  if (!vehicle_json || !controller_json || !scenario_json)
    return fail(VTVL_ERROR_NULL_ARGUMENT, "vehicle_json, controller_json or scenario_json is NULL");
  if (sample_capacity < 1) return fail(VTVL_ERROR_INVALID_INPUT, "sample_capacity: must be >= 1");
  return guarded([&] {
    const vtvl::VehicleParams v = vtvl::parse_vehicle_json(vehicle_json, "<vehicle>");
    const vtvl::ControllerParams c = vtvl::parse_controller_json(controller_json, "<controller>");
    const vtvl::ScenarioParams s = vtvl::parse_scenario_json(scenario_json, "<scenario>");
    auto ws = std::make_unique<vtvl_mission_workspace>();
    const vtvl::FlightPlanLimits lim{s.landing.max_speed_m_s, s.landing.max_acceleration_m_s2,
                                     s.landing.terminal_descent_speed_m_s};
    ws->plan = vtvl::FlightPlan(s.reference, lim, c.mission.terminal_descent_height_m, c.mission.max_depth_below_target_m,
                                s.duration_s, c.mission.takeoff_hover_height_m, c.mission.takeoff_hover_s);
    ws->mission = std::make_unique<vtvl::MissionManager>(c.mission, v.sensors);
    ws->samples.reserve(static_cast<std::size_t>(sample_capacity));
    *handle = ws.release();
    vtvl::capi::clear_error();
    return VTVL_OK;
  });
}

vtvl_error vtvl_mission_start(vtvl_mission_workspace* h, double t_s) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  return guarded([&] {
    h->mission->reset();
    h->mission->start(t_s);
    return VTVL_OK;
  });
}

vtvl_error vtvl_mission_on_samples(vtvl_mission_workspace* h, const vtvl_sensor_sample* samples, int n) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  const vtvl_error e = vtvl::capi::copy_samples(samples, n, h->samples);
  if (e != VTVL_OK) return e;
  return guarded([&] {
    h->mission->on_samples(h->samples, 0);
    return VTVL_OK;
  });
}

vtvl_error vtvl_mission_on_control_instant(vtvl_mission_workspace* h, double t_s, const double x_est[VTVL_NX]) {
  if (!h || !x_est) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or x_est is NULL");
  return guarded([&] {
    h->mission->on_control_instant(t_s, vtvl::capi::to_state(x_est), h->plan);
    return VTVL_OK;
  });
}

vtvl_error vtvl_mission_status_get(const vtvl_mission_workspace* h, vtvl_mission_status* s) {
  if (!h || !s) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or status is NULL");
  const vtvl::MissionManager& m = *h->mission;
  s->phase = static_cast<vtvl_mission_phase>(static_cast<int>(m.phase()));
  s->engine_on = m.engine_on() ? 1 : 0;
  s->controller_active = m.controller_active() ? 1 : 0;
  s->throttle_idle = m.throttle_idle() ? 1 : 0;
  s->touchdown_detected_s = m.touchdown_detected_s();
  return VTVL_OK;
}

vtvl_error vtvl_mission_plan(const vtvl_mission_workspace* h, double t_s, double position_ned_m[3],
                             double velocity_ned_m_s[3]) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  return guarded([&] {
    if (position_ned_m) vtvl::capi::copy_out(h->plan.position(t_s), position_ned_m);
    if (velocity_ned_m_s) vtvl::capi::copy_out(h->plan.velocity(t_s), velocity_ned_m_s);
    return VTVL_OK;
  });
}

vtvl_error vtvl_mission_cleanup(vtvl_mission_workspace* h) {
  delete h;
  return VTVL_OK;
}

const char* vtvl_mission_phase_string(vtvl_mission_phase phase) {
  const int p = vtvl::capi::enum_value(phase);
  if (p < VTVL_PHASE_PAD || p > VTVL_PHASE_ABORT) return "unknown";
  return vtvl::to_string(static_cast<vtvl::MissionPhase>(p));
}

}  // extern "C"
