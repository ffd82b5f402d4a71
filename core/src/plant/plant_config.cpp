// Plant configurations by name and the effects override rule of
// ../shared/docs/measured-data.md.
#include "vtvl/errors.hpp"
#include "vtvl/plant.hpp"

namespace vtvl {

PlantConfig make_plant_config(const VehicleParams& v, const std::string& name) {
  PlantConfig c;
  c.name = name;
  if (name != "ideal" && name != "mismatch")
    throw InputError("", "plant", "must be \"ideal\" or \"mismatch\", got \"" + name + "\"");
  const bool mismatch = name == "mismatch";
  c.motor_lag = mismatch;
  c.motor_rate_limit = mismatch;
  c.motor_travel_limit = mismatch;
  c.motor_time_constant_s = v.motor_time_constant_s;
  c.motor_rate_limit_rad_s = v.motor_rate_limit_rad_s;
  c.servo_reaction_torque = mismatch;  // paper section 4: a high-fidelity addition
  c.backlash = mismatch;
  c.backlash_half_width_rad = v.backlash_half_width_rad;
  c.compliance = mismatch;
  c.compliance_params = v.mount_compliance;
  c.servo = v.servo;
  c.throttle_kc = v.throttle_kc;
  c.throttle_ke = v.throttle_ke;
  c.cda_body_m2 = v.cda_body_m2;
  c.command_filter_cutoff_hz = v.command_filter_cutoff_hz;

  // Effects listed in the vehicle file switch on and override the base value.
  const Effects& e = v.effects;
  if (e.gimbal_backlash_half_width_rad) {
    c.backlash = true;
    c.backlash_half_width_rad = *e.gimbal_backlash_half_width_rad;
  }
  if (e.mount_compliance) {
    c.compliance = true;
    c.compliance_params = *e.mount_compliance;
  }
  if (e.gimbal_rate_limit_rad_s) {
    c.motor_rate_limit = true;
    c.motor_rate_limit_rad_s = *e.gimbal_rate_limit_rad_s;
  }
  if (e.servo_dynamics) c.servo = {*e.servo_dynamics, *e.servo_dynamics, *e.servo_dynamics};
  if (e.throttle_delay_s) c.throttle_delay_s = *e.throttle_delay_s;
  if (e.throttle_dynamics) {
    c.throttle_kc = (*e.throttle_dynamics)(0);
    c.throttle_ke = (*e.throttle_dynamics)(1);
  }
  if (e.thrust_scale) c.thrust_scale = *e.thrust_scale;
  if (e.aero_drag_cda_body_m2) c.cda_body_m2 = *e.aero_drag_cda_body_m2;
  if (e.cg_offset_m) c.cg_offset_m = *e.cg_offset_m;
  if (e.gyro_bias_rad_s) c.gyro_bias_rad_s = *e.gyro_bias_rad_s;
  if (e.ground_effect) {
    c.ground_effect_gain = e.ground_effect->gain;
    c.ground_effect_height_m = e.ground_effect->height_scale_m;
  }
  if (e.thrust_misalignment_rad) c.thrust_misalignment_rad = *e.thrust_misalignment_rad;
  if (e.servo_reaction_inertia_scale) {
    c.servo_reaction_torque = true;
    c.servo_reaction_inertia_scale = *e.servo_reaction_inertia_scale;
  }
  return c;
}

}  // namespace vtvl
