// EKF settings: validation, conversion from the controller file, status names.
#include <algorithm>
#include <cmath>
#include <string>

#include "vtvl/ekf.hpp"
#include "vtvl/errors.hpp"

namespace vtvl {

namespace {

[[noreturn]] void bad(const std::string& field, const std::string& msg) {
  throw InputError("<ekf settings>", field, msg);
}

void positive(double v, const char* field) {
  if (!std::isfinite(v) || v <= 0) bad(field, "must be finite and > 0");
}

void non_negative(double v, const char* field) {
  if (!std::isfinite(v) || v < 0) bad(field, "must be finite and >= 0");
}

}  // namespace

void EkfSettings::validate() const {
  positive(rate_hz, "rate_hz");
  positive(backlash_smoothing_rad, "backlash_smoothing_rad");
  if (actuator_substeps < 1 || actuator_substeps > 100) bad("actuator_substeps", "must be in [1, 100]");
  non_negative(gravity_override_m_s2, "gravity_override_m_s2");
  positive(gyro_bias_correlation_time_s, "gyro_bias_correlation_time_s");
  non_negative(play_noise_rad_sqrt_s, "play_noise_rad_sqrt_s");
  non_negative(gimbal_accel_noise_rad_s_sqrt_s, "gimbal_accel_noise_rad_s_sqrt_s");
  non_negative(flex_accel_noise_rad_s_sqrt_s, "flex_accel_noise_rad_s_sqrt_s");
  non_negative(throttle_accel_noise_sqrt_s, "throttle_accel_noise_sqrt_s");
  positive(initial_attitude_sigma_rad, "initial_attitude_sigma_rad");
  positive(initial_position_sigma_m, "initial_position_sigma_m");
  positive(initial_velocity_sigma_m_s, "initial_velocity_sigma_m_s");
  positive(initial_gyro_bias_sigma_rad_s, "initial_gyro_bias_sigma_rad_s");
  positive(initial_gimbal_sigma_rad, "initial_gimbal_sigma_rad");
  positive(initial_gimbal_rate_sigma_rad_s, "initial_gimbal_rate_sigma_rad_s");
  positive(initial_throttle_sigma, "initial_throttle_sigma");
  positive(initial_throttle_rate_sigma, "initial_throttle_rate_sigma");
  positive(nis_gate_z, "nis_gate_z");
  if (max_consecutive_rejections < 1) bad("max_consecutive_rejections", "must be >= 1");
}

EkfSettings ekf_settings(const EkfConfig& config) {
  EkfSettings s;
  s.rate_hz = config.rate_hz;
  const auto& inc = config.process_model_includes;
  const bool backlash = std::find(inc.begin(), inc.end(), "gimbal_backlash") != inc.end();
  s.model_backlash = backlash;
  s.model_motor = backlash;
  s.model_compliance = std::find(inc.begin(), inc.end(), "mount_compliance") != inc.end();
  return s;
}

const char* to_string(EkfStatus s) {
  switch (s) {
    case EkfStatus::ok: return "ok";
    case EkfStatus::not_setup: return "not_setup";
    case EkfStatus::non_finite: return "non_finite";
  }
  return "unknown";
}

}  // namespace vtvl
