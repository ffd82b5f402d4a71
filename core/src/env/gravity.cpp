// J2 gravitation and plumb-line gravity in ECEF (WGS-84 constants).
#include <cmath>

#include "vtvl/earth.hpp"

namespace vtvl {

// Gradient of U = GM/r [1 - J2 (a/r)^2 (3 z^2/r^2 - 1)/2] (the degree-2 zonal
// term of the geopotential, P2(sin psi) = (3 sin^2 psi - 1)/2).
Vec3 gravitation_j2_ecef(const Vec3& r_ecef_m) {
  const double r2 = r_ecef_m.squaredNorm();
  const double r = std::sqrt(r2);
  const double mu_r3 = wgs84::kGm_m3_s2 / (r2 * r);
  const double a_r2 = wgs84::kSemiMajorAxis_m * wgs84::kSemiMajorAxis_m / r2;
  const double z2_r2 = r_ecef_m.z() * r_ecef_m.z() / r2;
  const double k = 1.5 * wgs84::kJ2 * a_r2;
  const double fxy = -mu_r3 * (1.0 + k * (1.0 - 5.0 * z2_r2));
  const double fz = -mu_r3 * (1.0 + k * (3.0 - 5.0 * z2_r2));
  return Vec3(fxy * r_ecef_m.x(), fxy * r_ecef_m.y(), fz * r_ecef_m.z());
}

Vec3 centrifugal_ecef(const Vec3& r_ecef_m) {
  const double w2 = wgs84::kEarthRate_rad_s * wgs84::kEarthRate_rad_s;
  // -omega x (omega x r) with omega = (0, 0, w): w^2 (x, y, 0).
  return Vec3(w2 * r_ecef_m.x(), w2 * r_ecef_m.y(), 0.0);
}

Vec3 gravity_ecef(const Vec3& r_ecef_m) { return gravitation_j2_ecef(r_ecef_m) + centrifugal_ecef(r_ecef_m); }

}  // namespace vtvl
