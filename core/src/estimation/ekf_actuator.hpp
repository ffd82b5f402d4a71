// The EKF's actuator process model: command filter, servo motor, smooth
// backlash play, eq. 10 servo, mount flex per gimbal axis; eqs. 4-5 for the
// throttle. Mean and block covariance. See vtvl/ekf.hpp.
#pragma once
#include "vtvl/ekf.hpp"

namespace vtvl::ekf_detail {

using Vec5 = Eigen::Matrix<double, 5, 1>;
using Mat5 = Eigen::Matrix<double, 5, 5>;
using Mat4 = Eigen::Matrix4d;

struct ActuatorParams {
  double filter_tau_s = 1.0 / (2 * kPi * 100);  // command filter time constant [s]
  bool motor = false;                           // servo motor stage on
  double motor_tau_s = 0.02;                    // its time constant [s]
  double motor_rate_limit_rad_s = 0;            // its rate limit; 0 = none [rad/s]
  bool backlash = false;                        // play operator on
  Vec3 half_width_rad = Vec3::Zero();           // play half-width per axis [rad]
  double eps_rad = 1e-4;                        // softplus width [rad]
  bool compliance = false;                      // mount flex on
  Vec3 servo_wn_rad_s = Vec3::Constant(2 * kPi * 10);  // eq. 10 natural frequency per axis [rad/s]
  Vec3 servo_zeta = Vec3::Constant(0.7);        // eq. 10 damping per axis [-]
  double flex_wn_rad_s = 2 * kPi * 12;          // flex natural frequency [rad/s]
  double flex_zeta = 0.15;                      // flex damping [-]
  Vec3 motor_travel_limits_rad = Vec3::Constant(1);  // the plant's clamp on the motor commands [rad]
  double kc = 20, ke = 5;                       // eqs. 4-5 [-]
  double thrust_max_each_N = 26;                // T_max per engine [N]
  double h_nominal_s = 0.001;                   // nominal substep [s]
  int substeps = 5;                             // substeps per nominal IMU interval [-]
  Vec5 q_axis = Vec5::Zero();                   // process noise PSD per axis state [unit^2/s]
  double q_throttle_rate = 0;                   // process noise PSD on the xi rate [1/s^3]
};

struct ActuatorState {
  Vec4 cmd = Vec4::Zero();                      // filtered commands x, y, z, throttle
  Vec3 motor = Vec3::Zero();                    // servo motor angles [rad]
  Vec5 axis[3];                                 // per axis: play, gimbal, rate, flex, flex rate
  Vec2 throttle = Vec2::Zero();                 // xi, xi rate
  Mat5 P_axis[3];                               // covariance per axis block
  Eigen::Matrix2d P_throttle = Eigen::Matrix2d::Zero();  // covariance of (xi, xi rate)
};

class ActuatorModel {
 public:
  void setup(const ActuatorParams& p);
  const ActuatorParams& params() const { return p_; }
  // Advances mean and covariance by dt under the held command u.
  void propagate(ActuatorState& s, double dt, const Input& u) const;
  double sigma(double xi) const;        // eq. 5, >= 0
  double sigma_slope(double xi) const;  // d sigma / d xi

 private:
  // Servo + flex chain per axis for a substep h: x+ = Phi x + Gamma p_mean.
  void discretise(int axis, double h, Mat4& Phi, Vec4& Gamma) const;
  ActuatorParams p_;
  Mat4 phi_h_[3];
  Vec4 gamma_h_[3];
  Mat4 phi_step_[3];
  double ef_h_ = 0, em_h_ = 0;  // filter and motor factors of the nominal substep  // phi_h_^substeps: the chain over one nominal IMU interval
};

}  // namespace vtvl::ekf_detail
