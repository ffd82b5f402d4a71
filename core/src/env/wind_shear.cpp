// MIL-F-8785C wind shear: the logarithmic mean-wind profile near the ground.
#include <cmath>

#include "vtvl/wind.hpp"

namespace vtvl {

// MIL-F-8785C sec. 3.7.3.3: u = W20 ln(h/z0) / ln(20/z0), here referred to
// (W_ref, h_ref); z0 is the surface roughness length (0.15 ft: category C
// "other flight phases"). Below z0 the log law has no meaning: calm.
double shear_speed_m_s(const WindShear& s, double height_m) {
  const double z0_m = s.z0_ft * kFoot_m;
  if (!(height_m > z0_m)) return 0.0;
  return s.reference_speed_m_s * std::log(height_m / z0_m) / std::log(s.reference_height_m / z0_m);
}

Mat3 mean_wind_axes_to_ned(double from_direction_rad) {
  // Downwind is from + 180 deg: x = -(cos psi, sin psi, 0); z = down; y = z x x.
  const double c = std::cos(from_direction_rad), s = std::sin(from_direction_rad);
  Mat3 r;
  r.col(0) = Vec3(-c, -s, 0.0);
  r.col(1) = Vec3(s, -c, 0.0);
  r.col(2) = Vec3(0.0, 0.0, 1.0);
  return r;
}

Vec3 shear_wind_ned_m_s(const WindShear& s, double height_m) {
  return shear_speed_m_s(s, height_m) * mean_wind_axes_to_ned(deg2rad(s.from_direction_deg)).col(0);
}

}  // namespace vtvl
