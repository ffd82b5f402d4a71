// The paper's verification-stage baseline: a quaternion-error attitude PID
// with gravity and thrust feed-forward under an outer NED position PID.
//
// Outer loop: a_cmd = Kp e_p + Ki int e_p + Kd e_v (NED). The thrust vector
// m (a_cmd - g) fixes the thrust magnitude and the desired body +x axis; body
// +y is kept as close to east as that allows (the hover attitude of
// DESIGN.md). Inner loop: torque M = J (-Kp e_q - Ki int e_q - Kd omega) +
// omega x J omega with e_q = 2 sign(w) vec(q_des^-1 o q), mapped to the
// actuators by inverting the worked signs (eq. 8): pitch and yaw gimbal turn
// the thrust at the lever arm below the CG, the trim gives the roll couple.
#pragma once
#include "vtvl/controller.hpp"
#include "vtvl/model.hpp"
#include "vtvl/scenario.hpp"

namespace vtvl {

struct PidFfState {
  Vec3 position_integral = Vec3::Zero();  // int e_p dt [m s]
  Vec3 attitude_integral = Vec3::Zero();  // int e_q dt [rad s]
};

class PidFf {
 public:
  PidFf(const VehicleParams& vehicle, const PidGains& gains, const NmpcConfig& limits, const Reference& reference,
        double sample_time_s);
  void reset();
  // The command at t for the estimated state x and mass.
  Input step(double t_s, const State& x, double mass_kg);
  // Replaces the reference (a replanned flight plan).
  void set_reference(const Reference& reference) { reference_ = reference; }

 private:
  VehicleModel model_;
  PidGains k_;
  NmpcConfig limits_;
  Reference reference_;
  double dt_;
  double lever_m_ = 0.39;  // engines below the CG [m]
  double ring_m_ = 0.125;  // engine ring radius [m]
  PidFfState s_;
};

// Gains used when the controller file gives none (tuned on scenario I).
PidGains default_pid_gains();

}  // namespace vtvl
