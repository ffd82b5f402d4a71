// Quaternion PID + feed-forward baseline (see vtvl/pid_ff.hpp).
#include "vtvl/pid_ff.hpp"

#include <algorithm>
#include <cmath>

#include "vtvl/quaternion.hpp"

namespace vtvl {

PidGains default_pid_gains() {
  PidGains g;
  g.position_kp = Vec3(1.2, 1.2, 2.0);
  g.position_ki = Vec3(0.2, 0.2, 0.4);
  g.position_kd = Vec3(1.8, 1.8, 2.4);
  g.attitude_kp = Vec3(16.0, 25.0, 25.0);
  g.attitude_ki = Vec3(1.0, 2.0, 2.0);
  g.attitude_kd = Vec3(8.0, 9.0, 9.0);
  return g;
}

PidFf::PidFf(const VehicleParams& vehicle, const PidGains& gains, const NmpcConfig& limits, const Reference& reference,
             double sample_time_s)
    : model_(vehicle, kStandardGravity, false), k_(gains), limits_(limits), reference_(reference), dt_(sample_time_s) {
  const auto mounts = engine_mounts(vehicle);
  const MassProperties mp = model_.mass_properties(vehicle.fuel_initial_kg);
  lever_m_ = mp.cg_body_m(0) - mounts.front().position_body_m(0);
  ring_m_ = mounts.front().position_body_m.tail<2>().norm();
}

void PidFf::reset() { s_ = PidFfState{}; }

Input PidFf::step(double t, const State& x, double mass_kg) {
  const double g = model_.constants().gravity_m_s2;
  const Vec3 p = x.segment<3>(ix::pos), v = x.segment<3>(ix::vel);
  const Vec3 e_p = reference_.position(t) - p;
  const Vec3 e_v = reference_.velocity(t) - v;
  s_.position_integral += e_p * dt_;
  s_.position_integral = s_.position_integral.cwiseMax(-3.0).cwiseMin(3.0);  // anti wind-up
  Vec3 a_cmd = k_.position_kp.cwiseProduct(e_p) + k_.position_ki.cwiseProduct(s_.position_integral) +
               k_.position_kd.cwiseProduct(e_v);
  // Limit the horizontal demand to keep the tilt moderate.
  const double a_h = a_cmd.head<2>().norm(), a_h_max = 0.35 * g;
  if (a_h > a_h_max) a_cmd.head<2>() *= a_h_max / a_h;
  const Vec3 thrust_ned = mass_kg * (a_cmd - Vec3(0, 0, g));  // feed-forward of gravity
  const double T = thrust_ned.norm();
  const Vec3 x_d = thrust_ned / std::max(T, 1e-9);
  Vec3 y_d = Vec3::UnitY() - Vec3::UnitY().dot(x_d) * x_d;
  y_d.normalize();
  const Vec3 z_d = x_d.cross(y_d);
  Mat3 R_d;
  R_d << x_d, y_d, z_d;
  const Eigen::Quaterniond qd_e(R_d);
  const Vec4 q_d(qd_e.w(), qd_e.x(), qd_e.y(), qd_e.z());
  const Vec4 q = x.segment<4>(ix::q).normalized();
  const Vec4 q_d_inv(q_d(0), -q_d(1), -q_d(2), -q_d(3));
  const Vec4 q_e = quat_multiply<double>(q_d_inv, q);  // rotation from desired to actual, body axes
  const Vec3 e_q = 2.0 * (q_e(0) >= 0 ? 1.0 : -1.0) * q_e.tail<3>();
  s_.attitude_integral += e_q * dt_;
  // Room for the steady gimbal a CG offset needs (about 3 deg for 2 cm).
  s_.attitude_integral = s_.attitude_integral.cwiseMax(-1.0).cwiseMin(1.0);
  const Vec3 w = x.segment<3>(ix::omega);
  const MassProperties mp = model_.mass_properties(model_.fuel_for_mass(mass_kg));
  const Mat3& J = mp.inertia_kgm2;
  const Vec3 alpha = -k_.attitude_kp.cwiseProduct(e_q) - k_.attitude_ki.cwiseProduct(s_.attitude_integral) -
                     k_.attitude_kd.cwiseProduct(w);
  const Vec3 M = J * alpha + w.cross(J * w);

  // Thrust feed-forward: the body-x component of the demanded thrust.
  const Mat3 R = quat_to_rotation<double>(q);
  const double T_axial = std::max(0.3 * T, (R.transpose() * thrust_ned)(0));
  Input u;
  // Inverse of the worked signs: M_y = -l T sin dy, M_z = -l T sin dz, M_x = -r T sin dx.
  auto asin_clamped = [](double s) { return std::asin(std::clamp(s, -0.99, 0.99)); };
  u(iu::gimbal + 1) = asin_clamped(-M(1) / (lever_m_ * T_axial));
  u(iu::gimbal + 2) = asin_clamped(-M(2) / (lever_m_ * T_axial));
  u(iu::gimbal + 0) = asin_clamped(-M(0) / (ring_m_ * T_axial));
  for (int i = 0; i < 3; ++i) u(i) = std::clamp(u(i), -limits_.gimbal_abs_max_rad(i), limits_.gimbal_abs_max_rad(i));
  const double n_tmax = static_cast<double>(model_.constants().engines.size()) * model_.constants().thrust_max_each_N;
  u(iu::throttle) = std::clamp(T_axial / n_tmax, limits_.throttle_min, limits_.throttle_max);
  return u;
}

}  // namespace vtvl
