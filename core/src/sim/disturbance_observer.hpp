// Offset-free MPC: an integrating observer of the constant force and moment
// the NMPC's prediction model lacks (CG offset, drag, wind, actuator
// mismatch). Each controller instant it predicts the estimate forward over
// the last interval with the prediction model (its disturbance included) and
// moves the disturbance toward what explains the velocity and body-rate
// innovations. Without it a 2 cm lateral CG offset - inside the paper's
// disturbance bounds - makes the Table 1 NMPC diverge (see the README).
#pragma once
#include "vtvl/model.hpp"

namespace vtvl {

struct DisturbanceObserverSettings {
  double force_gain = 0.25;          // fraction of the innovation force taken per step [-]
  double moment_gain = 0.25;         // fraction of the innovation moment taken per step [-]
  double force_max_N = 10.0;         // clamp on |force| [N]
  double moment_max_Nm = 2.0;        // clamp on |moment| [N m]
  int rk4_substeps = 8;              // prediction substeps per interval
};

class DisturbanceObserver {
 public:
  DisturbanceObserver(const VehicleModel& prediction_model, const DisturbanceObserverSettings& s = {});
  // x_prev: the estimate at t_prev; u_before until t_switch, u_after to t; x_now the new estimate.
  // learn_force false holds the force (the feet still carry weight: their
  // reaction is no disturbance to carry into flight); the moment learns.
  void update(double t_prev, const State& x_prev, const Input& u_before, double t_switch, const Input& u_after,
              double t, const State& x_now, double mass_kg, bool learn_force = true);
  void set_moment_gain(double g) { s_.moment_gain = g; }  // the take-off's fast gain, then the flight's
  // Back to zero estimates and the constructor's gains.
  void reset() {
    s_ = s0_;
    env_ = Environment{};
  }
  const Vec3& force_ned_N() const { return env_.force_disturbance_ned_N; }
  const Vec3& moment_body_Nm() const { return env_.moment_disturbance_body_Nm; }

 private:
  void integrate(State& x, const Input& u, double dt, const MassProperties& mp) const;
  const VehicleModel& model_;
  DisturbanceObserverSettings s0_, s_;
  Environment env_;
};

}  // namespace vtvl
