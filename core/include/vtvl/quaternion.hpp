// Hamilton quaternions, scalar first, body -> NED; templated on the scalar so
// that the same code runs on doubles and on Eigen AutoDiff scalars.
#pragma once
#include <Eigen/Dense>

namespace vtvl {

template <class S>
using Quat4 = Eigen::Matrix<S, 4, 1>;  // (w, x, y, z)
template <class S>
using V3 = Eigen::Matrix<S, 3, 1>;
template <class S>
using M3 = Eigen::Matrix<S, 3, 3>;

// Active rotation matrix of a unit quaternion: v_ned = R(q) v_body.
template <class S>
M3<S> quat_to_rotation(const Quat4<S>& q) {
  const S w = q(0), x = q(1), y = q(2), z = q(3);
  M3<S> R;
  R(0, 0) = S(1) - S(2) * (y * y + z * z);
  R(0, 1) = S(2) * (x * y - w * z);
  R(0, 2) = S(2) * (x * z + w * y);
  R(1, 0) = S(2) * (x * y + w * z);
  R(1, 1) = S(1) - S(2) * (x * x + z * z);
  R(1, 2) = S(2) * (y * z - w * x);
  R(2, 0) = S(2) * (x * z - w * y);
  R(2, 1) = S(2) * (y * z + w * x);
  R(2, 2) = S(1) - S(2) * (x * x + y * y);
  return R;
}

// Hamilton product a o b.
template <class S>
Quat4<S> quat_multiply(const Quat4<S>& a, const Quat4<S>& b) {
  Quat4<S> r;
  r(0) = a(0) * b(0) - a(1) * b(1) - a(2) * b(2) - a(3) * b(3);
  r(1) = a(0) * b(1) + a(1) * b(0) + a(2) * b(3) - a(3) * b(2);
  r(2) = a(0) * b(2) - a(1) * b(3) + a(2) * b(0) + a(3) * b(1);
  r(3) = a(0) * b(3) + a(1) * b(2) - a(2) * b(1) + a(3) * b(0);
  return r;
}

// Kinematics with body rates: q_dot = 1/2 q o (0, omega) (paper-notes: eq. 15
// in the order that fits a body-to-NED quaternion).
template <class S>
Quat4<S> quat_derivative(const Quat4<S>& q, const V3<S>& w) {
  Quat4<S> d;
  d(0) = S(-0.5) * (q(1) * w(0) + q(2) * w(1) + q(3) * w(2));
  d(1) = S(0.5) * (q(0) * w(0) + q(2) * w(2) - q(3) * w(1));
  d(2) = S(0.5) * (q(0) * w(1) + q(3) * w(0) - q(1) * w(2));
  d(3) = S(0.5) * (q(0) * w(2) + q(1) * w(1) - q(2) * w(0));
  return d;
}

// Elementary active rotations (right-handed): R_y(a) e_x = (cos a, 0, -sin a).
inline Eigen::Matrix3d rot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, c, -s, 0, s, c;
  return R;
}
inline Eigen::Matrix3d rot_y(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d R;
  R << c, 0, s, 0, 1, 0, -s, 0, c;
  return R;
}
inline Eigen::Matrix3d rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}
// Installation from Euler angles (roll, pitch, yaw): R_z(yaw) R_y(pitch) R_x(roll).
inline Eigen::Matrix3d euler_zyx_to_rotation(const Eigen::Vector3d& rpy) {
  return rot_z(rpy(2)) * rot_y(rpy(1)) * rot_x(rpy(0));
}

// Tilt of the body +x axis from NED up [rad] (0 in hover).
inline double tilt_from_vertical(const Eigen::Vector4d& q) {
  const Eigen::Matrix3d R = quat_to_rotation<double>(q);
  const double up = -R(2, 0);  // (R e_x) . (-e_down)
  return std::acos(std::max(-1.0, std::min(1.0, up)));
}

}  // namespace vtvl
