// The EKF's strapdown mechanisation in the site's local NED frame and its
// error-state transition (see vtvl/ekf.hpp).
#pragma once
#include "vtvl/earth.hpp"
#include "vtvl/ekf.hpp"

namespace vtvl::ekf_detail {

using NavCov = Eigen::Matrix<double, ie::nav, ie::nav>;
using NavVec = Eigen::Matrix<double, ie::nav, 1>;

struct NavState {
  Vec4 q{1, 0, 0, 0};        // body -> NED [-]
  Vec3 p = Vec3::Zero();     // NED position relative to the start [m]
  Vec3 v = Vec3::Zero();     // NED velocity [m/s]
  Vec3 b = Vec3::Zero();     // gyro bias [rad/s]
  NavCov P = NavCov::Identity();  // navigation block of the covariance
};

struct NavParams {
  LocalFrame frame;                       // the site's NED frame
  Vec3 start_ned_m = Vec3::Zero();        // the start relative to the site [m]
  Vec3 earth_rate_ned = Vec3::Zero();     // Omega in NED [rad/s]
  double gravity_override_m_s2 = 0;       // > 0: constant gravity along down [m/s^2]
  double gyro_psd = 0;                    // gyro white noise density^2 [rad^2/s]
  double accel_psd = 0;                   // accelerometer white noise density^2 [m^2/s^3]
  double bias_sigma = 0;                  // stationary sigma of the bias wander [rad/s]
  double bias_tau_s = 100;                // its correlation time [s]
};

class NavModel {
 public:
  void setup(const NavParams& p) { p_ = p; }
  const NavParams& params() const { return p_; }
  // Plumb-line gravity in NED at a NED position relative to the start [m/s^2].
  Vec3 gravity_ned(const Vec3& p) const;
  // Advances by dt with the IMU samples at both ends (gyro w, specific force f).
  void propagate(NavState& s, double dt, const Vec3& w0, const Vec3& f0, const Vec3& w1, const Vec3& f1) const;
  // Adds a correction of the error state to the nominal state.
  static void inject(NavState& s, const NavVec& dx);

 private:
  NavParams p_;
};

}  // namespace vtvl::ekf_detail
