// Open-loop simulation with zero-order-held commands and dense output.
#include "vtvl/open_loop.hpp"

#include <algorithm>
#include <stdexcept>

namespace vtvl {

void open_loop_derivative(const VehicleModel& model, const VecX& x, const Input& u, const Environment& env, VecX& dx) {
  const double fuel = x(ix_fuel);
  const MassProperties mp = model.mass_properties(fuel);
  State xs = x.head<kNx>();
  State d;
  if (fuel > 0) {
    model.derivative(xs, u, mp, env, d);
    dx.head<kNx>() = d;
    dx(ix_fuel) = -model.fuel_flow_kg_s(xs);
  } else {
    // Flame-out: no thrust. Evaluate with a throttle state of zero thrust.
    State x0 = xs;
    x0(ix::throttle) = 0;
    model.derivative(x0, u, mp, env, d);
    dx.head<kNx>() = d;
    dx(ix::throttle) = 0;
    dx(ix::throttle_rate) = 0;
    dx(ix_fuel) = 0;
  }
}

OpenLoopResult simulate_open_loop(const VehicleModel& model, const VecX& x0, const std::vector<double>& t_cmd,
                                  const std::vector<Input>& u_cmd, double t_end, const OpenLoopSettings& settings) {
  if (x0.size() != kNxFuel) throw std::invalid_argument("simulate_open_loop: x0 must have 22 elements (21 states + fuel)");
  if (t_cmd.empty() || t_cmd.size() != u_cmd.size())
    throw std::invalid_argument("simulate_open_loop: need one command per command time, at least one");
  for (size_t k = 1; k < t_cmd.size(); ++k)
    if (!(t_cmd[k] > t_cmd[k - 1])) throw std::invalid_argument("simulate_open_loop: command times must increase");
  if (settings.method != "dp54" && settings.method != "rk4")
    throw std::invalid_argument("simulate_open_loop: method must be dp54 or rk4");

  OpenLoopResult res;
  VecX x = x0;
  const double t0 = t_cmd.front();
  const double dt_out = settings.output_dt_s;
  double next_out = t0;
  auto emit = [&](double t, const VecX& xv) {
    res.time_s.push_back(t);
    res.states.push_back(xv);
  };
  VecX interp(kNxFuel);
  auto on_step = [&](double ta, const VecX& xa, const VecX& fa, double tb, const VecX& xb, const VecX& fb) {
    if (dt_out <= 0) {
      emit(tb, xb);
      return;
    }
    while (next_out <= tb + 1e-12 && next_out <= t_end + 1e-12) {
      if (next_out <= ta) {
        next_out += dt_out;
        continue;
      }
      if (std::abs(next_out - tb) < 1e-12)
        interp = xb;
      else
        hermite_interpolate(ta, xa, fa, tb, xb, fb, next_out, interp);
      emit(next_out, interp);
      next_out = t0 + dt_out * std::round((next_out - t0) / dt_out + 1);
    }
  };
  emit(t0, x);
  next_out = t0 + (dt_out > 0 ? dt_out : 0);

  DormandPrince54 dp;
  Rk4 rk;
  if (settings.method == "dp54") {
    Dp54Settings s;
    s.rtol = settings.rtol;
    s.atol = settings.atol;
    dp.setup(kNxFuel, s);
  } else {
    rk.setup(kNxFuel);
  }
  VecX dx(kNxFuel);
  for (size_t k = 0; k < t_cmd.size(); ++k) {
    const double ta = std::max(t_cmd[k], t0);
    const double tb = std::min(k + 1 < t_cmd.size() ? t_cmd[k + 1] : t_end, t_end);
    if (!(tb > ta)) continue;
    const Input u = u_cmd[k];
    auto f = [&](double, const VecX& xv, VecX& d) { open_loop_derivative(model, xv, u, settings.environment, d); };
    if (settings.method == "dp54") {
      dp.restart();
      res.status = dp.integrate(f, ta, tb, x, on_step);
      if (res.status != IntegratorStatus::ok) break;
    } else {
      const int steps = std::max(1, static_cast<int>(std::ceil((tb - ta) / settings.rk4_step_s - 1e-9)));
      const double h = (tb - ta) / steps;
      for (int i = 0; i < steps; ++i) {
        const VecX xa = x;
        f(ta + i * h, xa, dx);
        const VecX fa = dx;
        rk.integrate(f, ta + i * h, ta + (i + 1) * h, 1, x);
        f(ta + (i + 1) * h, x, dx);
        on_step(ta + i * h, xa, fa, ta + (i + 1) * h, x, dx);
      }
      res.stats.rhs_evaluations += 6L * steps;
      res.stats.steps_accepted += steps;
    }
    if (settings.renormalize_quaternion) x.segment<4>(ix::q).normalize();
    if (!x.allFinite()) {
      res.status = IntegratorStatus::non_finite;
      break;
    }
  }
  if (settings.method == "dp54") res.stats = dp.stats();
  return res;
}

}  // namespace vtvl
