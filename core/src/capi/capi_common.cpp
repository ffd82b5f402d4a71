// The C shim's shared parts: the last error message of the thread, the version, the capabilities.
#include "capi/capi_common.hpp"

namespace vtvl::capi {

namespace {
thread_local std::string g_last_error;
}

vtvl_error fail(vtvl_error code, const char* what) noexcept {
  try {
    g_last_error = what ? what : "";
  } catch (...) {
  }
  return code;
}

void clear_error() noexcept { g_last_error.clear(); }

const char* last_error() noexcept { return g_last_error.c_str(); }

vtvl_error copy_samples(const vtvl_sensor_sample* in, int n, std::vector<SensorSample>& out, bool append) noexcept {
  if (!append) out.clear();
  if (n < 0) return fail(VTVL_ERROR_INVALID_INPUT, "n: must be >= 0");
  if (n > 0 && !in) return fail(VTVL_ERROR_NULL_ARGUMENT, "samples is NULL");
  if (out.size() + static_cast<std::size_t>(n) > out.capacity())
    return fail(VTVL_ERROR_CAPACITY, "more samples than the sample_capacity given to setup");
  for (int i = 0; i < n; ++i) {
    const int kind = enum_value(in[i].kind);
    if (kind < VTVL_SENSOR_IMU || kind > VTVL_SENSOR_LEG_CONTACT)
      return fail(VTVL_ERROR_INVALID_INPUT, "samples[].kind: unknown sensor kind");
    SensorSample s;
    s.t_s = in[i].t_s;
    s.kind = static_cast<SensorKind>(kind);
    for (int j = 0; j < 7; ++j) s.v[j] = in[i].v[j];
    out.push_back(s);
  }
  return VTVL_OK;
}

}  // namespace vtvl::capi

extern "C" {

const char* vtvl_version(void) {
#define VTVL_STR2(x) #x
#define VTVL_STR(x) VTVL_STR2(x)
  return VTVL_STR(VTVL_VERSION_MAJOR) "." VTVL_STR(VTVL_VERSION_MINOR) "." VTVL_STR(VTVL_VERSION_PATCH);
#undef VTVL_STR
#undef VTVL_STR2
}

unsigned vtvl_capabilities(void) {
  return VTVL_CAP_NMPC_SQP | VTVL_CAP_NMPC_RTI | VTVL_CAP_NMPC_SPARSE_QP | VTVL_CAP_NMPC_PLAY | VTVL_CAP_EKF |
         VTVL_CAP_OBSERVER | VTVL_CAP_BACKLASH_INVERSE | VTVL_CAP_MISSION | VTVL_CAP_FSW | VTVL_CAP_MODEL;
}

const char* vtvl_error_string(vtvl_error code) {
  switch (vtvl::capi::enum_value(code)) {
    case VTVL_OK: return "ok";
    case VTVL_ERROR_NULL_ARGUMENT: return "null argument";
    case VTVL_ERROR_INVALID_INPUT: return "invalid input";
    case VTVL_ERROR_NOT_SETUP: return "not set up";
    case VTVL_ERROR_NO_REFERENCE: return "no scenario reference";
    case VTVL_ERROR_OUT_OF_MEMORY: return "out of memory";
    case VTVL_ERROR_INTERNAL: return "internal error";
    case VTVL_ERROR_SETTINGS_SIZE: return "settings struct of another size";
    case VTVL_ERROR_CAPACITY: return "sample buffer full";
  }
  return "unknown error code";
}

const char* vtvl_last_error_message(void) { return vtvl::capi::last_error(); }

}  // extern "C"
