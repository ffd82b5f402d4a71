// The C shim over the NMPC's prediction model (vtvl.h, model section): RK4 of
// the drag-free flat-Earth model at a fixed mass, as the NMPC predicts.
#include <memory>

#include "capi/capi_common.hpp"
#include "control/nmpc_prediction.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/model.hpp"

using vtvl::capi::fail;
using vtvl::capi::guarded;

struct vtvl_model_workspace {
  std::unique_ptr<vtvl::VehicleModel> model;
  int substeps = 4;  // RK4 substeps per call
};

extern "C" {

vtvl_error vtvl_model_setup(const char* vehicle_json, const char* controller_json, vtvl_model_workspace** handle) {
  if (!handle) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  *handle = nullptr;
  if (!vehicle_json || !controller_json) return fail(VTVL_ERROR_NULL_ARGUMENT, "vehicle_json or controller_json is NULL");
  return guarded([&] {
    const vtvl::ControllerParams c = vtvl::parse_controller_json(controller_json, "<controller>");
    if (c.nmpc.rk4_substeps < 1) throw vtvl::InputError("<controller>", "nmpc.rk4_substeps", "must be >= 1");
    auto ws = std::make_unique<vtvl_model_workspace>();
    ws->model = std::make_unique<vtvl::VehicleModel>(vtvl::parse_vehicle_json(vehicle_json, "<vehicle>"),
                                                     c.nmpc.prediction_gravity_m_s2, false);
    ws->substeps = c.nmpc.rk4_substeps;
    *handle = ws.release();
    vtvl::capi::clear_error();
    return VTVL_OK;
  });
}

vtvl_error vtvl_model_step(const vtvl_model_workspace* h, double dt_s, const double x[VTVL_NX], const double u[VTVL_NU],
                           double mass_kg, double x_next[VTVL_NX]) {
  if (!h || !x || !u || !x_next) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, x, u or x_next is NULL");
  if (!(dt_s > 0)) return fail(VTVL_ERROR_INVALID_INPUT, "dt_s: must be > 0");
  return guarded([&] {
    vtvl::nmpc::Prediction p;
    p.model = h->model.get();
    p.mp = h->model->mass_properties(h->model->fuel_for_mass(mass_kg));
    p.sample_time_s = dt_s;
    p.substeps = h->substeps;
    vtvl::State xn;
    p.simulate(vtvl::capi::to_state(x), vtvl::capi::to_input(u), xn);
    vtvl::capi::copy_out(xn, x_next);
    return VTVL_OK;
  });
}

vtvl_error vtvl_model_hover(const vtvl_model_workspace* h, double mass_kg, double x[VTVL_NX], double u[VTVL_NU]) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  return guarded([&] {
    const double m = mass_kg < 0 ? h->model->mass_properties(h->model->vehicle().fuel_initial_kg).mass_kg : mass_kg;
    if (x) vtvl::capi::copy_out(h->model->hover_state(m), x);
    if (u) {
      u[0] = u[1] = u[2] = 0;
      u[3] = h->model->hover_trim(m).throttle_ratio;
    }
    return VTVL_OK;
  });
}

vtvl_error vtvl_model_initial_mass(const vtvl_model_workspace* h, double* mass_kg) {
  if (!h || !mass_kg) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or mass_kg is NULL");
  *mass_kg = h->model->mass_properties(h->model->vehicle().fuel_initial_kg).mass_kg;
  return VTVL_OK;
}

vtvl_error vtvl_model_cleanup(vtvl_model_workspace* h) {
  delete h;
  return VTVL_OK;
}

}  // extern "C"
