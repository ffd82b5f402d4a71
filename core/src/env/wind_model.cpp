// The combined wind: shear + Dryden turbulence + discrete gust.
#include <cmath>

#include "vtvl/errors.hpp"
#include "vtvl/wind.hpp"

namespace vtvl {

namespace {
// Disabled turbulence is never stepped: its parameters need not be valid.
DrydenParams usable_dryden(const DrydenParams& p) { return p.enabled ? p : DrydenParams{}; }
}  // namespace

WindModel::WindModel(const WindParams& params, std::uint64_t seed, double t0_s)
    : params_(params),
      R_wind_to_ned_(vtvl::mean_wind_axes_to_ned(deg2rad(params.shear.from_direction_deg))),
      turbulence_(usable_dryden(params.dryden), seed),
      t_s_(t0_s) {
  reset(seed, t0_s);
}

void WindModel::reset(std::uint64_t seed, double t0_s, double height_m) {
  turbulence_.set_height_m(height_m);
  turbulence_.reset(seed);
  t_s_ = t0_s;
  sample_ = evaluate(t0_s, height_m);
}

WindSample WindModel::evaluate(double t_s, double height_m) const {
  WindSample w;
  if (!params_.enabled) return w;
  w.shear_ned_m_s = shear_wind_ned_m_s(params_.shear, height_m);
  if (params_.gust.enabled) w.gust_ned_m_s = gust_ned_m_s(params_.gust, t_s);
  if (params_.dryden.enabled) {
    const TurbulenceSample& s = turbulence_.current();
    w.turbulence_wind_axes_m_s = s.velocity_m_s;
    w.turbulence_rates_rad_s = s.rates_rad_s;
    w.turbulence_ned_m_s = R_wind_to_ned_ * s.velocity_m_s;
  }
  w.wind_ned_m_s = w.shear_ned_m_s + w.gust_ned_m_s + w.turbulence_ned_m_s;
  return w;
}

const WindSample& WindModel::step(double t_s, double height_m) {
  const double dt = t_s - t_s_;
  if (!std::isfinite(t_s) || dt < 0) throw InputError("", "t_s", "must be finite and not before the last step");
  if (params_.enabled && params_.dryden.enabled) turbulence_.step(dt, height_m);
  t_s_ = t_s;
  sample_ = evaluate(t_s, height_m);
  return sample_;
}

}  // namespace vtvl
