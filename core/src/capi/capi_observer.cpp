// The C shim over the disturbance observer (vtvl.h, observer section).
#include <memory>

#include "capi/capi_common.hpp"
#include "sim/disturbance_observer.hpp"
#include "vtvl/controller.hpp"

using vtvl::capi::fail;
using vtvl::capi::guarded;

struct vtvl_observer_workspace {
  std::unique_ptr<vtvl::VehicleModel> model;  // the prediction model (the observer keeps a reference)
  std::unique_ptr<vtvl::DisturbanceObserver> observer;
};

extern "C" {

void vtvl_observer_default_settings(vtvl_observer_settings* s) {
  if (!s) return;
  const vtvl::DisturbanceObserverSettings d;
  s->size = sizeof(vtvl_observer_settings);
  s->force_gain = d.force_gain;
  s->moment_gain = d.moment_gain;
  s->force_max_N = d.force_max_N;
  s->moment_max_Nm = d.moment_max_Nm;
  s->rk4_substeps = d.rk4_substeps;
}

vtvl_error vtvl_observer_setup(const char* vehicle_json, const char* controller_json,
                               const vtvl_observer_settings* settings, vtvl_observer_workspace** handle) {
  if (!handle) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  *handle = nullptr;
  if (!vehicle_json || !controller_json || !settings)
    return fail(VTVL_ERROR_NULL_ARGUMENT, "vehicle_json, controller_json or settings is NULL");
  if (!vtvl::capi::settings_size_ok(settings))
    return fail(VTVL_ERROR_SETTINGS_SIZE, "settings->size: fill the settings with vtvl_observer_default_settings");
  return guarded([&] {
    vtvl::DisturbanceObserverSettings d;
    d.force_gain = settings->force_gain;
    d.moment_gain = settings->moment_gain;
    d.force_max_N = settings->force_max_N;
    d.moment_max_Nm = settings->moment_max_Nm;
    d.rk4_substeps = settings->rk4_substeps;
    if (!(d.force_gain >= 0 && d.force_gain <= 1)) throw vtvl::InputError("<vtvl_observer_settings>", "force_gain", "must be in [0, 1]");
    if (!(d.moment_gain >= 0 && d.moment_gain <= 1)) throw vtvl::InputError("<vtvl_observer_settings>", "moment_gain", "must be in [0, 1]");
    if (!(d.force_max_N >= 0)) throw vtvl::InputError("<vtvl_observer_settings>", "force_max_N", "must be >= 0");
    if (!(d.moment_max_Nm >= 0)) throw vtvl::InputError("<vtvl_observer_settings>", "moment_max_Nm", "must be >= 0");
    if (d.rk4_substeps < 1) throw vtvl::InputError("<vtvl_observer_settings>", "rk4_substeps", "must be >= 1");
    const vtvl::ControllerParams c = vtvl::parse_controller_json(controller_json, "<controller>");
    auto ws = std::make_unique<vtvl_observer_workspace>();
    ws->model = std::make_unique<vtvl::VehicleModel>(vtvl::parse_vehicle_json(vehicle_json, "<vehicle>"),
                                                     c.nmpc.prediction_gravity_m_s2, false);
    ws->observer = std::make_unique<vtvl::DisturbanceObserver>(*ws->model, d);
    *handle = ws.release();
    vtvl::capi::clear_error();
    return VTVL_OK;
  });
}

vtvl_error vtvl_observer_reset(vtvl_observer_workspace* h) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  h->observer->reset();
  return VTVL_OK;
}

vtvl_error vtvl_observer_update(vtvl_observer_workspace* h, double t_prev, const double x_prev[VTVL_NX],
                                const double u_before[VTVL_NU], double t_switch, const double u_after[VTVL_NU],
                                double t, const double x_now[VTVL_NX], double mass_kg, int learn_force) {
  if (!h || !x_prev || !u_before || !u_after || !x_now)
    return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, x_prev, u_before, u_after or x_now is NULL");
  return guarded([&] {
    using namespace vtvl::capi;
    h->observer->update(t_prev, to_state(x_prev), to_input(u_before), t_switch, to_input(u_after), t, to_state(x_now),
                        mass_kg, learn_force != 0);
    return VTVL_OK;
  });
}

vtvl_error vtvl_observer_set_moment_gain(vtvl_observer_workspace* h, double gain) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  if (!(gain >= 0 && gain <= 1)) return fail(VTVL_ERROR_INVALID_INPUT, "gain: must be in [0, 1]");
  h->observer->set_moment_gain(gain);
  return VTVL_OK;
}

vtvl_error vtvl_observer_estimate(const vtvl_observer_workspace* h, double force_ned_N[3], double moment_body_Nm[3]) {
  if (!h || !force_ned_N || !moment_body_Nm) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, force or moment is NULL");
  vtvl::capi::copy_out(h->observer->force_ned_N(), force_ned_N);
  vtvl::capi::copy_out(h->observer->moment_body_Nm(), moment_body_Nm);
  return VTVL_OK;
}

vtvl_error vtvl_observer_cleanup(vtvl_observer_workspace* h) {
  delete h;
  return VTVL_OK;
}

}  // extern "C"
