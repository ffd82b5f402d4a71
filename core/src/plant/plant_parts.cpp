// The parts of the plant's right-hand side; see plant/plant_parts.hpp.
#include "plant/plant_parts.hpp"

#include <algorithm>
#include <cmath>

#include "vtvl/earth.hpp"
#include "vtvl/quaternion.hpp"
#include "vtvl/throttle_map.hpp"

namespace vtvl::plant_parts {

namespace {
constexpr double kFastMotorTau_s = 1e-3;  // the rate-limited motor's catch-up time (no lag of its own)
}  // namespace

Input actuator_input(const VehicleParams& veh, const PlantConfig& cfg, const Input& u_held, double throttle_command,
                     bool engine_on) {
  Input u_in;
  for (int i = 0; i < 3; ++i)
    u_in(i) = cfg.motor_travel_limit ? std::clamp(u_held(i), -veh.motor_travel_limits_rad(i), veh.motor_travel_limits_rad(i))
                                     : u_held(i);
  // A running engine does not go below idle; a cut one takes no throttle.
  u_in(3) = engine_on ? std::clamp(throttle_command, veh.idle_throttle, 1.0) : 0.0;
  return u_in;
}

Vec3 actuator_derivatives(const PlantConfig& cfg, const Input& u_in, const VecX& x, VecX& dx) {
  // Command filter (section 4: first order at the cutoff).
  const double tau_f = 1.0 / (2 * kPi * cfg.command_filter_cutoff_hz);
  for (int i = 0; i < 4; ++i) dx(px::cmd + i) = (u_in(i) - x(px::cmd + i)) / tau_f;
  Vec3 gimbal_acc;
  for (int i = 0; i < 3; ++i) {
    // Servo motor: first-order lag and/or rate limit; without either it is the command. With the rate
    // limit alone the motor is the filtered command while that turns slower than the limit (no lag), and
    // catches up within kFastMotorTau_s after it has been held at the limit.
    double dm;
    if (cfg.motor_lag) {
      dm = (x(px::cmd + i) - x(px::motor + i)) / std::max(cfg.motor_time_constant_s, 1e-6);
      if (cfg.motor_rate_limit) dm = std::clamp(dm, -cfg.motor_rate_limit_rad_s, cfg.motor_rate_limit_rad_s);
    } else if (cfg.motor_rate_limit) {
      dm = std::clamp(dx(px::cmd + i) + (x(px::cmd + i) - x(px::motor + i)) / kFastMotorTau_s,
                      -cfg.motor_rate_limit_rad_s, cfg.motor_rate_limit_rad_s);
    } else {
      dm = dx(px::cmd + i);
    }
    dx(px::motor + i) = dm;
    // Backlash (play operator): the gimbal side moves only while the motor pushes on a flank.
    double dplay = dm;
    if (cfg.backlash) {
      const double gap = x(px::motor + i) - x(px::play + i);
      const double hw = cfg.backlash_half_width_rad(i);
      const bool pushing = (gap >= hw && dm > 0) || (gap <= -hw && dm < 0);
      dplay = pushing ? dm : 0.0;
    }
    dx(px::play + i) = dplay;
    // Eq. 10: spring-damper from the gimbal side of the play to the gimbal inertia.
    const double wn = 2 * kPi * cfg.servo[i].natural_freq_hz, z = cfg.servo[i].damping_ratio;
    const double acc = wn * wn * (x(px::play + i) - x(px::gimbal + i)) - 2 * z * wn * x(px::gimbal_rate + i);
    gimbal_acc(i) = acc;
    dx(px::gimbal + i) = x(px::gimbal_rate + i);
    dx(px::gimbal_rate + i) = acc;
    // Mount compliance: the thrust axis follows the gimbal through a flex.
    if (cfg.compliance) {
      const double wc = 2 * kPi * cfg.compliance_params.natural_freq_hz, zc = cfg.compliance_params.damping_ratio;
      dx(px::flex + i) = x(px::flex_rate + i);
      dx(px::flex_rate + i) = wc * wc * (x(px::gimbal + i) - x(px::flex + i)) - 2 * zc * wc * x(px::flex_rate + i);
    } else {
      dx(px::flex + i) = x(px::gimbal_rate + i);
      dx(px::flex_rate + i) = acc;
    }
  }
  return gimbal_acc;
}

double throttle_derivatives(const PlantConfig& cfg, double spool_down_tau_s, bool engine_on, const VecX& x,
                            VecX& dx) {
  const double ke = cfg.throttle_ke, kc = cfg.throttle_kc;
  const double xi = x(px::throttle);
  const double sigma = effective_throttle(ke, xi);
  if (engine_on) {
    dx(px::throttle) = x(px::throttle_rate);
    dx(px::throttle_rate) = kc * (x(px::cmd + 3) - sigma) - kc * x(px::throttle_rate);
  } else {  // spool-down after the cut: first order to zero
    dx(px::throttle) = -xi / spool_down_tau_s;
    dx(px::throttle_rate) = -x(px::throttle_rate) / spool_down_tau_s;
  }
  return sigma;
}

Vec3 thrust_axis_angles(const PlantConfig& cfg, const VecX& x) {
  return cfg.compliance ? Vec3(x.segment<3>(px::flex)) : Vec3(x.segment<3>(px::gimbal));
}

Propulsion propulsion(const PlantConfig& cfg, const VehicleParams& veh, const std::vector<EngineGeometry>& engines,
                      const Mat3& R_misalignment, double sigma, double fuel_kg, bool engine_on, double height_m,
                      const Vec3& axis_angle, const Vec3& cg_body_m) {
  Propulsion p;
  double thrust = fuel_kg > 0 ? sigma * veh.thrust_max_each_N * cfg.thrust_scale : 0.0;
  if (cfg.ground_effect_gain > 0)
    thrust *= 1.0 + cfg.ground_effect_gain * std::exp(-std::max(0.0, height_m) / cfg.ground_effect_height_m);
  p.thrust_each = thrust;
  const Mat3 R_gimbal = R_misalignment * rot_z(axis_angle(2)) * rot_y(axis_angle(1));
  const Vec3 local(std::cos(axis_angle(0)), 0, -std::sin(axis_angle(0)));  // R_y(dx) e_x
  for (const EngineGeometry& e : engines) {
    const Vec3 dir = R_gimbal * (e.install * local);
    const Vec3 f = thrust * dir;
    p.force_body += f;
    p.moment_body += (e.position_body_m - cg_body_m).cross(f);
  }
  p.fuel_flow = fuel_kg > 0 && engine_on
                    ? static_cast<double>(engines.size()) * (veh.fuel_idle_kg_s + veh.fuel_per_thrust_kg_per_N_s * thrust)
                    : 0.0;
  return p;
}

BodyDrag body_drag(double air_density_kg_m3, const Vec3& cda_body_m2, const Vec3& v_air_body_m_s,
                   const Vec3& cp_minus_cg_body_m) {
  BodyDrag d;
  d.force_body = (-0.5 * air_density_kg_m3 * v_air_body_m_s.norm()) * cda_body_m2.cwiseProduct(v_air_body_m_s);
  d.moment_body = cp_minus_cg_body_m.cross(d.force_body);
  return d;
}

Feet feet_of(const LandingGear& gear) {
  return Feet{gear.feet_body_m, gear.stiffness_N_m, gear.damping_N_s_m, gear.friction_coefficient,
              gear.friction_slip_speed_m_s};
}

AltimeterRange altimeter_range(const SensorParams& sp, const Mat3& R, const Vec3& p_ned, const Vec3& cg_body_m,
                               double ground_down_m) {
  const Vec3 p_alt = p_ned + R * (sp.altimeter_position_body_m - cg_body_m);
  const Vec3 beam = -R.col(0);
  AltimeterRange a;
  a.range_m = sp.altimeter_range_max_m;
  if (beam(2) > 1e-3) {
    a.range_m = (ground_down_m - p_alt(2)) / beam(2);
    const bool valid = a.range_m >= sp.altimeter_range_min_m && a.range_m <= sp.altimeter_range_max_m;
    a.flag = valid ? 1 : (a.range_m < sp.altimeter_range_min_m ? -1 : 0);
  }
  return a;
}

double feet_height(const Feet& feet, const Vec3& p_ned, const Mat3& R, const Vec3& cg_body_m, double ground_down_m) {
  double height = 1e9;
  for (const Vec3& f : feet.body_m) {
    const Vec3 pf = p_ned + R * (f - cg_body_m);
    height = std::min(height, ground_down_m - pf(2));
  }
  return height;
}

Contact ground_contact(const Feet& feet, const Vec3& p_ned, const Vec3& v_ned, const Mat3& R, const Vec3& w_rel,
                       const Vec3& cg_body_m, double ground_down_m) {
  Contact c;
  for (size_t k = 0; k < feet.body_m.size(); ++k) {
    const Vec3 r = feet.body_m[k] - cg_body_m;
    const Vec3 pf = p_ned + R * r;
    const double pen = pf(2) - ground_down_m;
    if (pen <= 0) continue;
    const Vec3 vf = v_ned + R * w_rel.cross(r);
    const double fn = std::max(0.0, feet.k * pen + feet.c * vf(2));
    if (fn <= 0) continue;
    c.contact = true;
    c.foot_normal_N[k] = fn;
    const Vec2 vt(vf(0), vf(1));
    const Vec2 ft = -feet.mu * fn * vt / std::sqrt(vt.squaredNorm() + feet.slip * feet.slip);
    const Vec3 F(ft(0), ft(1), -fn);
    c.force_ned += F;
    c.moment_body += r.cross(R.transpose() * F);
  }
  return c;
}

Vec3 ecef_acceleration(const PlantConfig& cfg, const EcefFrame& frame, const Vec3& dr, const Vec3& v_ecef,
                       const Vec3& force_ned, double mass_kg) {
  Vec3 acc_ecef;
  if (!cfg.gravity) {
    acc_ecef = Vec3::Zero();
  } else if (cfg.flat_earth) {
    acc_ecef = frame.R_ned_to_ecef * Vec3(0, 0, frame.flat_gravity_m_s2);
  } else {
    const Vec3 r_ecef = frame.site_ecef_m + dr;
    acc_ecef = cfg.j2 ? gravity_ecef(r_ecef)
                      : Vec3(-wgs84::kGm_m3_s2 * r_ecef / std::pow(r_ecef.norm(), 3) + centrifugal_ecef(r_ecef));
    if (cfg.earth_rotation) acc_ecef -= 2.0 * frame.earth_rate_ecef.cross(v_ecef);
    else acc_ecef -= centrifugal_ecef(r_ecef);
  }
  acc_ecef += frame.R_ned_to_ecef * force_ned / mass_kg;
  return acc_ecef;
}

}  // namespace vtvl::plant_parts
