// The C shim over the backlash inverse (vtvl.h, backlash inverse section).
#include <cmath>
#include <memory>

#include "capi/capi_common.hpp"
#include "sim/backlash_inverse.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/vehicle.hpp"

using vtvl::capi::fail;
using vtvl::capi::guarded;

struct vtvl_backlash_inverse_workspace {
  vtvl::BacklashInverse inverse;
};

extern "C" {

vtvl_error vtvl_backlash_inverse_settings_from_file(const char* vehicle_json, const char* controller_json,
                                                    vtvl_backlash_inverse_settings* s) {
  if (!vehicle_json || !controller_json || !s)
    return fail(VTVL_ERROR_NULL_ARGUMENT, "vehicle_json, controller_json or settings is NULL");
  return guarded([&] {
    const vtvl::VehicleParams v = vtvl::parse_vehicle_json(vehicle_json, "<vehicle>");
    const vtvl::ControllerParams c = vtvl::parse_controller_json(controller_json, "<controller>");
    const vtvl::Vec3 hw = v.effects.gimbal_backlash_half_width_rad ? *v.effects.gimbal_backlash_half_width_rad
                                                                   : v.backlash_half_width_rad;
    s->size = sizeof(vtvl_backlash_inverse_settings);
    vtvl::capi::copy_out(hw, s->half_width_rad);
    vtvl::capi::copy_out(v.motor_travel_limits_rad, s->travel_limits_rad);
    s->dead_zone_rad = c.compensation.dead_zone_rad;
    return VTVL_OK;
  });
}

vtvl_error vtvl_backlash_inverse_setup(const vtvl_backlash_inverse_settings* s, vtvl_backlash_inverse_workspace** handle) {
  if (!handle) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  *handle = nullptr;
  if (!s) return fail(VTVL_ERROR_NULL_ARGUMENT, "settings is NULL");
  if (!vtvl::capi::settings_size_ok(s))
    return fail(VTVL_ERROR_SETTINGS_SIZE, "settings->size: fill the settings with vtvl_backlash_inverse_settings_from_file");
  for (int i = 0; i < 3; ++i) {
    if (!(std::isfinite(s->half_width_rad[i]) && s->half_width_rad[i] >= 0))
      return fail(VTVL_ERROR_INVALID_INPUT, "half_width_rad: must be finite and >= 0");
    if (!(std::isfinite(s->travel_limits_rad[i]) && s->travel_limits_rad[i] > 0))
      return fail(VTVL_ERROR_INVALID_INPUT, "travel_limits_rad: must be finite and > 0");
  }
  if (!(std::isfinite(s->dead_zone_rad) && s->dead_zone_rad >= 0))
    return fail(VTVL_ERROR_INVALID_INPUT, "dead_zone_rad: must be finite and >= 0");
  return guarded([&] {
    *handle = new vtvl_backlash_inverse_workspace{vtvl::BacklashInverse(
        vtvl::capi::to_vec3(s->half_width_rad), vtvl::capi::to_vec3(s->travel_limits_rad), s->dead_zone_rad)};
    vtvl::capi::clear_error();
    return VTVL_OK;
  });
}

vtvl_error vtvl_backlash_inverse_reset(vtvl_backlash_inverse_workspace* h, const double u[VTVL_NU]) {
  if (!h || !u) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or u is NULL");
  h->inverse.reset(vtvl::capi::to_input(u));
  return VTVL_OK;
}

vtvl_error vtvl_backlash_inverse_apply(vtvl_backlash_inverse_workspace* h, const double u_desired[VTVL_NU],
                                       double u_out[VTVL_NU]) {
  if (!h || !u_desired || !u_out) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, u_desired or u_out is NULL");
  vtvl::capi::copy_out(h->inverse.apply(vtvl::capi::to_input(u_desired)), u_out);
  return VTVL_OK;
}

vtvl_error vtvl_backlash_inverse_cleanup(vtvl_backlash_inverse_workspace* h) {
  delete h;
  return VTVL_OK;
}

}  // extern "C"
