// Open-loop simulation of the flat-Earth vehicle model under a zero-order-
// held command sequence, with fuel burn: the plant state is the 21 model
// states plus the fuel mass [kg] (index 21).
#pragma once
#include <string>
#include <vector>

#include "vtvl/integrators.hpp"
#include "vtvl/model.hpp"

namespace vtvl {

constexpr int kNxFuel = kNx + 1;  // model states + fuel mass
constexpr int ix_fuel = kNx;      // index of the fuel mass [kg]

struct OpenLoopSettings {
  std::string method = "dp54";     // "dp54" (adaptive) | "rk4" (fixed step)
  double rtol = 1e-4;              // DP54 relative tolerance
  double atol = 1e-7;              // DP54 absolute tolerance
  double rk4_step_s = 1e-3;        // RK4 step [s]
  double output_dt_s = 0.01;       // output sample interval [s]; <= 0: accepted steps only
  Environment environment;         // constant wind and air density
  bool renormalize_quaternion = true;  // project q onto |q| = 1 after each segment
};

struct OpenLoopResult {
  std::vector<double> time_s;       // output instants [s]
  std::vector<VecX> states;         // 22-vectors at those instants
  IntegratorStats stats;            // integrator work
  IntegratorStatus status = IntegratorStatus::ok;
};

// dx for the 22-state (model + fuel). Fuel flow stops and thrust ends when the
// tanks are empty.
void open_loop_derivative(const VehicleModel& model, const VecX& x, const Input& u, const Environment& env, VecX& dx);

// Commands u_cmd[k] hold on [t_cmd[k], t_cmd[k+1]); the integrator restarts at
// each command instant, where f is discontinuous.
OpenLoopResult simulate_open_loop(const VehicleModel& model, const VecX& x0, const std::vector<double>& t_cmd,
                                  const std::vector<Input>& u_cmd, double t_end, const OpenLoopSettings& settings);

}  // namespace vtvl
