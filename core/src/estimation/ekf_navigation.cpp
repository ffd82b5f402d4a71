// The EKF's strapdown mechanisation (see ekf_navigation.hpp).
#include "estimation/ekf_navigation.hpp"

#include "estimation/ekf_math.hpp"

namespace vtvl::ekf_detail {

Vec3 NavModel::gravity_ned(const Vec3& p) const {
  if (p_.gravity_override_m_s2 > 0) return Vec3(0, 0, p_.gravity_override_m_s2);
  const Vec3 r = p_.frame.ned_to_ecef_position(p_.start_ned_m + p);
  return p_.frame.ecef_to_ned_vector(gravity_ecef(r));
}

void NavModel::propagate(NavState& s, double dt, const Vec3& w0, const Vec3& f0, const Vec3& w1,
                         const Vec3& f1) const {
  if (!(dt > 0)) return;
  const Vec3& Om = p_.earth_rate_ned;
  const Mat3 R0 = quat_to_rotation<double>(s.q);
  const Vec3 w_inertial = 0.5 * (w0 + w1) - s.b;        // trapezoid, bias removed
  const Vec3 w_rel = w_inertial - R0.transpose() * Om;  // relative to NED
  const Vec4 q1 = quat_multiply<double>(s.q, quat_exp(w_rel * dt)).normalized();
  const Mat3 R1 = quat_to_rotation<double>(q1);
  const Vec3 g = gravity_ned(s.p);
  const Vec3 a = 0.5 * (R0 * f0 + R1 * f1) + g - 2.0 * Om.cross(s.v);
  const Vec3 v1 = s.v + dt * a;
  s.p += 0.5 * dt * (s.v + v1);
  s.v = v1;
  s.q = q1;

  // Error-state transition (right attitude error).
  NavCov F = NavCov::Identity();
  F.block<3, 3>(ie::att, ie::att) = quat_to_rotation<double>(quat_exp(w_inertial * dt)).transpose();
  F.block<3, 3>(ie::att, ie::gyro_bias) = -dt * Mat3::Identity();
  const Mat3 Fvth = -dt * R0 * skew(0.5 * (f0 + f1));
  F.block<3, 3>(ie::vel, ie::att) = Fvth;
  F.block<3, 3>(ie::vel, ie::vel) = Mat3::Identity() - 2.0 * dt * skew(Om);
  F.block<3, 3>(ie::pos, ie::vel) = dt * Mat3::Identity();
  F.block<3, 3>(ie::pos, ie::att) = 0.5 * dt * Fvth;
  const double ab = p_.bias_tau_s > 0 ? std::exp(-dt / p_.bias_tau_s) : 1.0;
  F.block<3, 3>(ie::gyro_bias, ie::gyro_bias) = ab * Mat3::Identity();

  NavVec q = NavVec::Zero();
  q.segment<3>(ie::att).setConstant(p_.gyro_psd * dt);
  q.segment<3>(ie::vel).setConstant(p_.accel_psd * dt);
  q.segment<3>(ie::pos).setConstant(p_.accel_psd * dt * dt * dt / 3.0);
  q.segment<3>(ie::gyro_bias).setConstant(p_.bias_sigma * p_.bias_sigma * (1.0 - ab * ab));
  const NavCov FP = F.lazyProduct(s.P);
  NavCov P = FP.lazyProduct(F.transpose());
  P.diagonal() += q;
  // Position-velocity cross term of the integrated accelerometer noise.
  for (int i = 0; i < 3; ++i) {
    P(ie::pos + i, ie::vel + i) += 0.5 * p_.accel_psd * dt * dt;
    P(ie::vel + i, ie::pos + i) += 0.5 * p_.accel_psd * dt * dt;
  }
  s.P = P;
}

void NavModel::inject(NavState& s, const NavVec& dx) {
  s.q = quat_multiply<double>(s.q, quat_exp(dx.segment<3>(ie::att))).normalized();
  s.p += dx.segment<3>(ie::pos);
  s.v += dx.segment<3>(ie::vel);
  s.b += dx.segment<3>(ie::gyro_bias);
}

}  // namespace vtvl::ekf_detail
