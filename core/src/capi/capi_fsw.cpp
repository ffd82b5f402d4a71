// The C shim over vtvl::FlightSoftware (vtvl.h, flight-software section).
#include <memory>

#include "capi/capi_common.hpp"
#include "vtvl/flight_software.hpp"
#include "vtvl/flight_software_link.hpp"
#include "vtvl/mission.hpp"
#include "vtvl/nmpc.hpp"

using vtvl::capi::fail;
using vtvl::capi::guarded;

struct vtvl_fsw_workspace {
  vtvl::FlightSoftware fsw;
  std::vector<vtvl::SensorSample> samples;  // one call's samples (capacity: sample_capacity)
};

namespace {
constexpr int kDefaultSampleCapacity = 4096;
}

extern "C" {

vtvl_error vtvl_fsw_settings_from_file(const char* controller_json, const char* scenario_json, vtvl_fsw_settings* s) {
  if (!controller_json || !scenario_json || !s)
    return fail(VTVL_ERROR_NULL_ARGUMENT, "controller_json, scenario_json or settings is NULL");
  return guarded([&] {
    const vtvl::ControllerParams c = vtvl::parse_controller_json(controller_json, "<controller>");
    const vtvl::ScenarioParams sc = vtvl::parse_scenario_json(scenario_json, "<scenario>");
    const vtvl::FlightSoftwareConfig d;
    s->size = sizeof(vtvl_fsw_settings);
    s->nmpc_method = static_cast<vtvl_nmpc_method>(static_cast<int>(vtvl::nmpc_settings(c.nmpc).method));
    s->max_solve_time_s = d.nmpc_max_solve_time_s;
    s->flight_test = sc.landing.mode == "flight_test" ? 1 : 0;
    s->disturbance_observer = d.disturbance_observer ? 1 : 0;
    s->sample_capacity = kDefaultSampleCapacity;
    return VTVL_OK;
  });
}

vtvl_error vtvl_fsw_setup(const char* vehicle_json, const char* controller_json, const char* scenario_json,
                          const vtvl_fsw_settings* settings, vtvl_fsw_workspace** handle) {
  if (!handle) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  *handle = nullptr;
  if (!vehicle_json || !controller_json || !scenario_json || !settings)
    return fail(VTVL_ERROR_NULL_ARGUMENT, "vehicle_json, controller_json, scenario_json or settings is NULL");
  if (!vtvl::capi::settings_size_ok(settings))
    return fail(VTVL_ERROR_SETTINGS_SIZE, "settings->size: fill the settings with vtvl_fsw_settings_from_file");
  return guarded([&] {
    const int method = vtvl::capi::enum_value(settings->nmpc_method);
    if (method != VTVL_NMPC_METHOD_SQP && method != VTVL_NMPC_METHOD_RTI)
      throw vtvl::InputError("<vtvl_fsw_settings>", "nmpc_method", "unknown value");
    if (settings->sample_capacity < 1) throw vtvl::InputError("<vtvl_fsw_settings>", "sample_capacity", "must be >= 1");
    vtvl::FlightSoftwareConfig fc;
    fc.controller = "nmpc";
    fc.nmpc_method = method == VTVL_NMPC_METHOD_RTI ? "rti" : "sqp";
    fc.nmpc_max_solve_time_s = settings->max_solve_time_s;
    fc.flight_test = settings->flight_test != 0;
    fc.disturbance_observer = settings->disturbance_observer != 0;
    fc.sample_capacity = static_cast<std::size_t>(settings->sample_capacity);
    auto ws = std::make_unique<vtvl_fsw_workspace>();
    ws->fsw.setup(vtvl::parse_vehicle_json(vehicle_json, "<vehicle>"),
                  vtvl::parse_controller_json(controller_json, "<controller>"),
                  vtvl::parse_scenario_json(scenario_json, "<scenario>"), fc);
    ws->samples.reserve(fc.sample_capacity);
    *handle = ws.release();
    vtvl::capi::clear_error();
    return VTVL_OK;
  });
}

vtvl_error vtvl_fsw_reset(vtvl_fsw_workspace* h, const double x0[VTVL_NX], const double u0[VTVL_NU]) {
  if (!h || !x0 || !u0) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, x0 or u0 is NULL");
  return guarded([&] {
    h->fsw.reset(vtvl::capi::to_state(x0), vtvl::capi::to_input(u0));
    h->fsw.start_mission(0.0);
    return VTVL_OK;
  });
}

vtvl_error vtvl_fsw_sensors(vtvl_fsw_workspace* h, double t_s, const vtvl_sensor_sample* samples, int n) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  if (!h->fsw.is_reset()) return fail(VTVL_ERROR_NOT_SETUP, "vtvl_fsw_reset not called");
  const vtvl_error e = vtvl::capi::copy_samples(samples, n, h->samples);
  if (e != VTVL_OK) return e;
  return guarded([&] {
    h->fsw.sense(t_s, h->samples.data(), h->samples.size());
    return VTVL_OK;
  });
}

vtvl_error vtvl_fsw_step(vtvl_fsw_workspace* h, double t_s, double t_apply_s, vtvl_fsw_output* out) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  if (!h->fsw.is_reset()) return fail(VTVL_ERROR_NOT_SETUP, "vtvl_fsw_reset not called");
  return guarded([&] {
    vtvl::FlightSoftware& f = h->fsw;
    f.step(t_s, t_apply_s);
    if (out) {
      using vtvl::capi::copy_out;
      copy_out(f.controller_command(), out->u_controller);
      copy_out(f.pending_command(), out->u_motor);
      copy_out(f.estimate(), out->x_est);
      out->mass_kg = f.mass_kg();
      copy_out(f.disturbance_force_ned_N(), out->disturbance_force_ned_N);
      copy_out(f.disturbance_moment_body_Nm(), out->disturbance_moment_body_Nm);
      out->nmpc_stepped = f.nmpc_stepped() ? 1 : 0;
      vtvl::capi::fill_nmpc_info(f.nmpc()->info(), &out->nmpc);
      out->phase = f.mission() ? static_cast<vtvl_mission_phase>(static_cast<int>(f.mission()->phase()))
                               : VTVL_PHASE_FLIGHT;
      out->engine_on = f.engine_on() ? 1 : 0;
    }
    return VTVL_OK;
  });
}

vtvl_error vtvl_fsw_actuators(vtvl_fsw_workspace* h, double t_s, double u_out[VTVL_NU], int* engine_on) {
  if (!h || !u_out) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or u_out is NULL");
  if (!h->fsw.is_reset()) return fail(VTVL_ERROR_NOT_SETUP, "vtvl_fsw_reset not called");
  return guarded([&] {
    if (engine_on) *engine_on = h->fsw.engine_on() ? 1 : 0;
    vtvl::capi::copy_out(h->fsw.actuate(t_s), u_out);
    return VTVL_OK;
  });
}

vtvl_error vtvl_fsw_status_get(const vtvl_fsw_workspace* h, double t_s, vtvl_fsw_status* out) {
  if (!h || !out) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or status is NULL");
  if (!h->fsw.is_reset()) return fail(VTVL_ERROR_NOT_SETUP, "vtvl_fsw_reset not called");
  return guarded([&] {
    using vtvl::capi::copy_out;
    const vtvl::FlightSoftware& f = h->fsw;
    vtvl::FlightSoftwareStatus s;
    vtvl::flight_software_status(f, t_s, s);  // the closed loop's own telemetry
    out->t_s = s.t_s;
    copy_out(s.estimate, out->x_est);
    out->mass_kg = s.mass_kg;
    copy_out(s.applied, out->u_applied);
    out->throttle_applied = s.applied_throttle;
    copy_out(s.pending, out->u_pending);
    copy_out(s.tracked, out->plan_position_ned_m);
    const vtvl::MissionManager* m = f.mission();
    out->flight_test = m ? 1 : 0;
    copy_out(m ? f.plan()->target() : vtvl::Vec3(vtvl::Vec3::Zero()), out->plan_target_ned_m);
    out->phase = m ? static_cast<vtvl_mission_phase>(s.phase) : VTVL_PHASE_FLIGHT;
    out->engine_on = s.engine_on ? 1 : 0;
    out->touchdown_detected_s = m ? m->touchdown_detected_s() : -1.0;
    out->controller_time_s = f.controller_time_s();
    out->command_non_finite = f.command_non_finite() ? 1 : 0;
    out->n_events = 0;
    if (m) {
      out->n_events = static_cast<int>(m->events().size());
      for (int i = 0; i < out->n_events && i < VTVL_FSW_MAX_EVENTS; ++i) {
        out->event_t_s[i] = m->events()[static_cast<size_t>(i)].first;
        out->event_phase[i] = static_cast<vtvl_mission_phase>(static_cast<int>(m->events()[static_cast<size_t>(i)].second));
      }
    }
    out->abort_reason = m ? m->abort_reason().c_str() : "";
    return VTVL_OK;
  });
}

vtvl_error vtvl_fsw_cleanup(vtvl_fsw_workspace* h) {
  delete h;
  return VTVL_OK;
}

}  // extern "C"
