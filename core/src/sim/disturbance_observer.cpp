// Integrating force/moment disturbance observer for offset-free NMPC.
#include "sim/disturbance_observer.hpp"

#include <algorithm>

namespace vtvl {

DisturbanceObserver::DisturbanceObserver(const VehicleModel& m, const DisturbanceObserverSettings& s)
    : model_(m), s0_(s), s_(s) {}

void DisturbanceObserver::integrate(State& x, const Input& u, double dt, const MassProperties& mp) const {
  if (dt <= 0) return;
  const int n = std::max(1, static_cast<int>(std::ceil(s_.rk4_substeps * dt / 0.1)));
  const double h = dt / n;
  State k1, k2, k3, k4;
  for (int i = 0; i < n; ++i) {
    model_.derivative(x, u, mp, env_, k1);
    model_.derivative(x + 0.5 * h * k1, u, mp, env_, k2);
    model_.derivative(x + 0.5 * h * k2, u, mp, env_, k3);
    model_.derivative(x + h * k3, u, mp, env_, k4);
    x += (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  x.segment<4>(ix::q).normalize();
}

void DisturbanceObserver::update(double t_prev, const State& x_prev, const Input& u_before, double t_switch,
                                 const Input& u_after, double t, const State& x_now, double mass_kg,
                                 bool learn_force) {
  const double dt = t - t_prev;
  if (dt <= 0) return;
  const MassProperties mp = model_.mass_properties(model_.fuel_for_mass(mass_kg));
  State x = x_prev;
  const double ts = std::clamp(t_switch, t_prev, t);
  integrate(x, u_before, ts - t_prev, mp);
  integrate(x, u_after, t - ts, mp);
  const Vec3 dv = x_now.segment<3>(ix::vel) - x.segment<3>(ix::vel);
  const Vec3 dw = x_now.segment<3>(ix::omega) - x.segment<3>(ix::omega);
  Vec3 F = env_.force_disturbance_ned_N + (learn_force ? s_.force_gain : 0.0) * mp.mass_kg * dv / dt;
  Vec3 M = env_.moment_disturbance_body_Nm + s_.moment_gain * mp.inertia_kgm2 * dw / dt;
  if (F.norm() > s_.force_max_N) F *= s_.force_max_N / F.norm();
  if (M.norm() > s_.moment_max_Nm) M *= s_.moment_max_Nm / M.norm();
  if (F.allFinite()) env_.force_disturbance_ned_N = F;
  if (M.allFinite()) env_.moment_disturbance_body_Nm = M;
}

}  // namespace vtvl
