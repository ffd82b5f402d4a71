// Common numeric types and the layout of the 21-state vehicle model (eq. 1).
#pragma once
#include <Eigen/Dense>

namespace vtvl {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Mat3 = Eigen::Matrix3d;
using VecX = Eigen::VectorXd;
using MatX = Eigen::MatrixXd;

constexpr int kNx = 21;  // model states (eq. 1, Table 1)
constexpr int kNu = 4;   // inputs: gimbal command x (trim), y (pitch), z (yaw), throttle ratio
constexpr int kNy = 9;   // outputs: body rates, NED position, NED velocity

using State = Eigen::Matrix<double, kNx, 1>;
using Input = Eigen::Matrix<double, kNu, 1>;
using Output = Eigen::Matrix<double, kNy, 1>;
using StateMatrix = Eigen::Matrix<double, kNx, kNx>;
using InputMatrix = Eigen::Matrix<double, kNx, kNu>;

// Offsets of each block of the state vector x (eq. 1).
namespace ix {
constexpr int q = 0;              // quaternion body->NED, scalar first [-]
constexpr int omega = 4;          // body rates relative to the local NED frame [rad/s]
constexpr int pos = 7;            // NED position of the CG relative to the start [m]
constexpr int vel = 10;           // NED velocity [m/s]
constexpr int gimbal = 13;        // gimbal angles x (trim), y (pitch), z (yaw) [rad]
constexpr int gimbal_rate = 16;   // gimbal rates [rad/s]
constexpr int throttle = 19;      // engine throttle state xi (eq. 4) [-]
constexpr int throttle_rate = 20; // its rate [1/s]
}  // namespace ix

// Offsets of the input vector u.
namespace iu {
constexpr int gimbal = 0;    // commanded gimbal angles x, y, z [rad]
constexpr int throttle = 3;  // commanded throttle ratio sigma_u in [0, 1] [-]
}  // namespace iu

constexpr double kPi = 3.14159265358979323846;
constexpr double kStandardGravity = 9.80665;  // [m/s^2]
inline constexpr double deg2rad(double d) { return d * kPi / 180.0; }
inline constexpr double rad2deg(double r) { return r * 180.0 / kPi; }

}  // namespace vtvl
