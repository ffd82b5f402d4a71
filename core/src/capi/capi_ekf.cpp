// The C shim over vtvl::Ekf (vtvl.h, EKF section).
#include <memory>

#include "capi/capi_common.hpp"
#include "vtvl/ekf.hpp"

using vtvl::capi::fail;
using vtvl::capi::guarded;

struct vtvl_ekf_workspace {
  vtvl::Ekf ekf;
  std::vector<vtvl::SensorSample> samples;  // capacity: settings.sample_capacity
  std::vector<vtvl::EkfCommand> commands;   // capacity: kMaxCommands
};

namespace {

constexpr int kMaxCommands = 64;  // commands one update takes
static_assert(static_cast<int>(vtvl::EkfStatus::ok) == 0 && static_cast<int>(vtvl::EkfStatus::not_setup) == 1 &&
              static_cast<int>(vtvl::EkfStatus::non_finite) == 2);

void fill(const vtvl::EkfSettings& e, vtvl_ekf_settings* s) {
  s->size = sizeof(vtvl_ekf_settings);
  s->rate_hz = e.rate_hz;
  s->model_backlash = e.model_backlash ? 1 : 0;
  s->model_compliance = e.model_compliance ? 1 : 0;
  s->use_encoders = e.use_encoders ? 1 : 0;
  s->use_load_cell = e.use_load_cell ? 1 : 0;
  s->earth_rotation = e.earth_rotation ? 1 : 0;
  s->sample_capacity = 1024;
}

}  // namespace

extern "C" {

void vtvl_ekf_default_settings(vtvl_ekf_settings* s) {
  if (s) fill(vtvl::EkfSettings{}, s);
}

vtvl_error vtvl_ekf_settings_from_file(const char* controller_json, vtvl_ekf_settings* s) {
  if (!controller_json || !s) return fail(VTVL_ERROR_NULL_ARGUMENT, "controller_json or settings is NULL");
  return guarded([&] {
    fill(vtvl::ekf_settings(vtvl::parse_controller_json(controller_json, "<controller>").ekf), s);
    return VTVL_OK;
  });
}

vtvl_error vtvl_ekf_setup(const char* vehicle_json, const vtvl_ekf_settings* settings, vtvl_ekf_workspace** handle) {
  if (!handle) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  *handle = nullptr;
  if (!vehicle_json || !settings) return fail(VTVL_ERROR_NULL_ARGUMENT, "vehicle_json or settings is NULL");
  if (!vtvl::capi::settings_size_ok(settings))
    return fail(VTVL_ERROR_SETTINGS_SIZE, "settings->size: fill the settings with vtvl_ekf_settings_from_file");
  return guarded([&] {
    if (settings->sample_capacity < 1) throw vtvl::InputError("<vtvl_ekf_settings>", "sample_capacity", "must be >= 1");
    vtvl::EkfSettings e;
    e.rate_hz = settings->rate_hz;
    e.model_backlash = e.model_motor = settings->model_backlash != 0;
    e.model_compliance = settings->model_compliance != 0;
    e.use_encoders = settings->use_encoders != 0;
    e.use_load_cell = settings->use_load_cell != 0;
    e.earth_rotation = settings->earth_rotation != 0;
    auto ws = std::make_unique<vtvl_ekf_workspace>();
    ws->ekf.setup(vtvl::parse_vehicle_json(vehicle_json, "<vehicle>"), e);
    ws->samples.reserve(static_cast<std::size_t>(settings->sample_capacity));
    ws->commands.reserve(kMaxCommands);
    *handle = ws.release();
    vtvl::capi::clear_error();
    return VTVL_OK;
  });
}

vtvl_error vtvl_ekf_reset(vtvl_ekf_workspace* h, double t_s, const double x0[VTVL_NX], double fuel_kg) {
  if (!h || !x0) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or x0 is NULL");
  return guarded([&] {
    h->ekf.reset(t_s, vtvl::capi::to_state(x0), vtvl::Vec3::Zero(), fuel_kg);
    return VTVL_OK;
  });
}

vtvl_error vtvl_ekf_update(vtvl_ekf_workspace* h, double t_end_s, const vtvl_sensor_sample* samples, int n,
                           const vtvl_ekf_command* commands, int n_commands, vtvl_ekf_info* info) {
  if (!h || !commands) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or commands is NULL");
  if (n_commands < 1 || n_commands > kMaxCommands)
    return fail(VTVL_ERROR_INVALID_INPUT, "n_commands: must be in [1, 64]");
  const vtvl_error e = vtvl::capi::copy_samples(samples, n, h->samples);
  if (e != VTVL_OK) return e;
  return guarded([&] {
    h->commands.clear();
    for (int i = 0; i < n_commands; ++i)
      h->commands.push_back(vtvl::EkfCommand{commands[i].t_s, vtvl::capi::to_input(commands[i].u)});
    h->ekf.update(t_end_s, h->samples, h->commands);
    if (info) {
      const vtvl::EkfInfo& i = h->ekf.info();
      info->status = static_cast<int>(i.status);
      info->imu_samples = i.imu_samples;
      info->attitude_rejected = i.attitude_rejected;
      info->position_rejected = i.position_rejected;
      info->nis = i.nis;
      info->nis_dof = i.nis_dof;
    }
    return VTVL_OK;
  });
}

vtvl_error vtvl_ekf_state(const vtvl_ekf_workspace* h, double x[VTVL_NX], double play_rad[3], double* mass_kg) {
  if (!h || !x) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or x is NULL");
  return guarded([&] {
    vtvl::capi::copy_out(h->ekf.state(), x);
    if (play_rad) vtvl::capi::copy_out(h->ekf.play_rad(), play_rad);
    if (mass_kg) *mass_kg = h->ekf.mass_kg();
    return VTVL_OK;
  });
}

vtvl_error vtvl_ekf_cleanup(vtvl_ekf_workspace* h) {
  delete h;
  return VTVL_OK;
}

}  // extern "C"
