// The plant's actuator chains integrated alone under a command series; see
// plant_parts::actuator_chain in plant/plant_parts.hpp.
#include <algorithm>
#include <stdexcept>

#include "plant/plant_parts.hpp"
#include "vtvl/integrators.hpp"
#include "vtvl/throttle_map.hpp"

namespace vtvl::plant_parts {

std::vector<VecX> actuator_chain(const VehicleParams& veh, const PlantConfig& cfg, const std::vector<double>& t_cmd,
                                 const std::vector<Input>& u_cmd, const std::vector<bool>& engine_on,
                                 const Vec3& gimbal0, double sigma0, const std::vector<double>& t_out) {
  if (t_cmd.empty() || t_cmd.size() != u_cmd.size())
    throw std::invalid_argument("actuator_chain: t_cmd and u_cmd need one row per command, at least one");
  if (!engine_on.empty() && engine_on.size() != t_cmd.size())
    throw std::invalid_argument("actuator_chain: engine_on must be empty or one flag per command");
  for (size_t k = 1; k < t_cmd.size(); ++k)
    if (!(t_cmd[k] > t_cmd[k - 1])) throw std::invalid_argument("actuator_chain: t_cmd must increase strictly");
  for (size_t k = 0; k < t_out.size(); ++k)
    if (!(t_out[k] >= (k ? t_out[k - 1] : 0.0)))
      throw std::invalid_argument("actuator_chain: t_out must be non-decreasing from 0");
  const double delay = cfg.throttle_delay_s;
  // The command row in force at t (the first before the first command).
  auto row_at = [&](double t) {
    const auto it = std::upper_bound(t_cmd.begin(), t_cmd.end(), t + 1e-12);
    return it == t_cmd.begin() ? size_t{0} : static_cast<size_t>(it - t_cmd.begin() - 1);
  };
  // Breakpoints: commands, delayed throttle switches, outputs.
  std::vector<double> breaks(t_cmd.begin(), t_cmd.end());
  if (delay > 0) {
    breaks.push_back(delay);  // the first command takes over from sigma0
    for (double t : t_cmd) breaks.push_back(t + delay);
  }
  breaks.insert(breaks.end(), t_out.begin(), t_out.end());
  // The plant stops at every IMU instant (sensor samples, turbulence, the play's projection): so does this.
  const double dt_imu = 1.0 / veh.sensors.imu_rate_hz;
  const double t_last = t_out.empty() ? 0.0 : t_out.back();
  for (long n = 1; static_cast<double>(n) * dt_imu < t_last + dt_imu; ++n) breaks.push_back(static_cast<double>(n) * dt_imu);
  std::sort(breaks.begin(), breaks.end());

  VecX x = VecX::Zero(px::n);
  for (int i = 0; i < 3; ++i)
    for (int blk : {px::cmd, px::motor, px::play, px::gimbal, px::flex}) x(blk + i) = gimbal0(i);
  x(px::throttle) = throttle_state_for(cfg.throttle_ke, sigma0);
  x(px::cmd + 3) = sigma0;

  DormandPrince54 dp;
  Dp54Settings s;
  s.rtol = cfg.rtol;
  s.atol = cfg.atol;
  s.h_max = 1.0 / veh.sensors.imu_rate_hz;
  dp.setup(px::n, s);

  std::vector<VecX> out;
  out.reserve(t_out.size());
  size_t next_out = 0;
  double t = 0;
  auto emit = [&]() {
    while (next_out < t_out.size() && t_out[next_out] <= t + 1e-12) {
      out.push_back(x);
      ++next_out;
    }
  };
  emit();
  for (double tb : breaks) {
    if (next_out >= t_out.size()) break;
    if (!(tb > t + 1e-12)) continue;
    const size_t k = row_at(t);
    const bool on = engine_on.empty() || engine_on[k];
    // The throttle through its transport delay: the command in force `delay` earlier (sigma0 before t = 0).
    const double tq = t - delay;
    const double throttle = delay > 0 ? (tq + 1e-12 < 0 ? sigma0 : u_cmd[row_at(tq)](3)) : u_cmd[k](3);
    const Input u_in = actuator_input(veh, cfg, u_cmd[k], throttle, on);
    auto rhs = [&](double, const VecX& xs, VecX& dx) {
      dx.setZero();
      actuator_derivatives(cfg, u_in, xs, dx);
      throttle_derivatives(cfg, veh.spool_down_time_constant_s, on, xs, dx);
    };
    dp.restart();
    const IntegratorStatus st = dp.integrate(rhs, t, tb, x);
    if (st != IntegratorStatus::ok) throw std::runtime_error(std::string("actuator_chain: ") + to_string(st));
    t = tb;
    if (cfg.backlash)  // the plant's projection: the play within its half-width
      for (int i = 0; i < 3; ++i) {
        const double hw = cfg.backlash_half_width_rad(i);
        x(px::play + i) = std::clamp(x(px::play + i), x(px::motor + i) - hw, x(px::motor + i) + hw);
      }
    emit();
  }
  return out;
}

}  // namespace vtvl::plant_parts
