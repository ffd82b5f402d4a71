// Backlash inverse: the controller's command is where the gimbal side of the
// play should go; the motor is sent past it by the half-width in the
// direction of motion, so the play lands on the command (Tao & Kokotovic's
// inverse with a dead zone against chatter). The play position is tracked
// by the ideal play operator driven by the compensated commands.
#pragma once
#include <algorithm>

#include "vtvl/types.hpp"

namespace vtvl {

class BacklashInverse {
 public:
  // half_width: play per axis [rad]; limits: the servo motor's travel [rad]
  // (vehicle file gimbal.motor.travel_limits_deg: with travel >= command
  // limit + half-width the gimbal side reaches every command the controller
  // may issue); dead_zone: a desired move smaller than this holds the motor [rad].
  BacklashInverse(const Vec3& half_width, const Vec3& limits, double dead_zone)
      : hw_(half_width), lim_(limits), dz_(dead_zone) {}

  void reset(const Input& u) {
    play_ = u.head<3>();
    motor_ = u.head<3>();
  }

  // The motor command for the desired gimbal-side command u_des.
  Input apply(const Input& u_des) {
    Input c = u_des;
    for (int i = 0; i < 3; ++i) {
      const double d = u_des(i);
      double m = motor_(i);
      if (d > play_(i) + dz_) m = d + hw_(i);
      else if (d < play_(i) - dz_) m = d - hw_(i);
      m = std::clamp(m, -lim_(i), lim_(i));
      motor_(i) = m;
      play_(i) = std::clamp(play_(i), m - hw_(i), m + hw_(i));
      c(i) = m;
    }
    return c;
  }

 private:
  Vec3 hw_, lim_;
  double dz_;
  Vec3 play_ = Vec3::Zero(), motor_ = Vec3::Zero();
};

}  // namespace vtvl
