// MIL-F-8785C discrete gust: the 1-cosine shape, per NED axis.
#include <cmath>

#include "vtvl/wind.hpp"

namespace vtvl {

// MIL-F-8785C sec. 3.7.4: v = V_m/2 (1 - cos(pi x / d_m)) for 0 <= x <= d_m,
// then V_m (the gust is a ramp to a held value, not a pulse); x is the
// distance the frozen gust has been carried past the vehicle.
Vec3 gust_ned_m_s(const GustParams& g, double t_s) {
  Vec3 v = Vec3::Zero();
  if (t_s < g.start_s) return v;
  const double x = g.convection_speed_m_s * (t_s - g.start_s);
  for (int i = 0; i < 3; ++i) {
    const double dm = g.length_m(i), vm = g.amplitude_m_s(i);
    v(i) = (dm > 0 && x < dm) ? 0.5 * vm * (1.0 - std::cos(kPi * x / dm)) : vm;
  }
  return v;
}

}  // namespace vtvl
