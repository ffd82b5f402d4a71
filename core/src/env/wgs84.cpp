// WGS-84 geodetic <-> ECEF conversions and the local NED frame.
#include <algorithm>
#include <cmath>

#include "vtvl/earth.hpp"

namespace vtvl {

double prime_vertical_radius_m(double latitude_rad) {
  const double s = std::sin(latitude_rad);
  return wgs84::kSemiMajorAxis_m / std::sqrt(1.0 - wgs84::kEccentricitySq * s * s);
}

// TR8350.2 eq. 4-14.
Vec3 geodetic_to_ecef(const Geodetic& g) {
  const double e2 = wgs84::kEccentricitySq;
  const double sl = std::sin(g.latitude_rad), cl = std::cos(g.latitude_rad);
  const double n = prime_vertical_radius_m(g.latitude_rad);
  return Vec3((n + g.height_m) * cl * std::cos(g.longitude_rad),
              (n + g.height_m) * cl * std::sin(g.longitude_rad),
              (n * (1.0 - e2) + g.height_m) * sl);
}

// Heikkinen (1982), "Geschlossene Formeln zur Berechnung raeumlicher
// geodaetischer Koordinaten aus rechtwinkligen Koordinaten", as summarised in
// e.g. Zhu (1994). The latitude is then polished by one Newton step on
// f(phi) = p sin(phi) - z cos(phi) - e^2 N sin(phi) cos(phi) = 0 (the point
// lies on the ellipsoid normal at phi), and h comes from the form
// h = p cos(phi) + z sin(phi) - a sqrt(1 - e^2 sin^2 phi), which does not
// divide by cos(phi) and so stays exact at the poles.
Geodetic ecef_to_geodetic(const Vec3& r) {
  const double a = wgs84::kSemiMajorAxis_m;
  const double b = wgs84::kSemiMinorAxis_m;
  const double e2 = wgs84::kEccentricitySq;
  const double ep2 = wgs84::kSecondEccentricitySq;
  const double x = r.x(), y = r.y(), z = r.z();
  const double p = std::hypot(x, y);

  Geodetic g;
  g.longitude_rad = std::atan2(y, x);

  double lat;
  if (p < 1e-3) {
    // On (or within 1 mm of) the polar axis: the normal is the axis itself.
    lat = z >= 0 ? kPi / 2 : -kPi / 2;
  } else {
    const double e4 = e2 * e2;
    const double F = 54.0 * b * b * z * z;
    const double G = p * p + (1.0 - e2) * z * z - e2 * (a * a - b * b);
    const double c = e4 * F * p * p / (G * G * G);
    const double s = std::cbrt(1.0 + c + std::sqrt(c * c + 2.0 * c));
    const double k = s + 1.0 + 1.0 / s;
    const double P = F / (3.0 * k * k * G * G);
    const double Q = std::sqrt(1.0 + 2.0 * e4 * P);
    const double r0_arg = 0.5 * a * a * (1.0 + 1.0 / Q) - P * (1.0 - e2) * z * z / (Q * (1.0 + Q)) -
                          0.5 * P * p * p;
    const double r0 = -(P * e2 * p) / (1.0 + Q) + std::sqrt(std::max(r0_arg, 0.0));
    const double pm = p - e2 * r0;
    const double V = std::sqrt(pm * pm + (1.0 - e2) * z * z);
    const double z0 = b * b * z / (a * V);
    lat = std::atan2(z + ep2 * z0, p);

    // One Newton step on f(phi) (see above).
    const double sl = std::sin(lat), cl = std::cos(lat);
    const double w2 = 1.0 - e2 * sl * sl;
    const double n = a / std::sqrt(w2);
    const double f = p * sl - z * cl - e2 * n * sl * cl;
    const double dn = n * e2 * sl * cl / w2;  // dN/dphi
    const double df = p * cl + z * sl - e2 * (dn * sl * cl + n * (cl * cl - sl * sl));
    if (df != 0.0) lat -= f / df;
  }
  g.latitude_rad = lat;
  const double sl = std::sin(lat), cl = std::cos(lat);
  g.height_m = p * cl + z * sl - a * std::sqrt(1.0 - e2 * sl * sl);
  return g;
}

Mat3 rotation_ecef_to_ned(double latitude_rad, double longitude_rad) {
  const double sl = std::sin(latitude_rad), cl = std::cos(latitude_rad);
  const double so = std::sin(longitude_rad), co = std::cos(longitude_rad);
  Mat3 r;
  r << -sl * co, -sl * so, cl,  //
      -so, co, 0.0,             //
      -cl * co, -cl * so, -sl;
  return r;
}

LocalFrame make_local_frame(const Geodetic& site) {
  LocalFrame f;
  f.origin = site;
  f.origin_ecef_m = geodetic_to_ecef(site);
  f.R_ned_to_ecef = rotation_ecef_to_ned(site.latitude_rad, site.longitude_rad).transpose();
  return f;
}

Vec3 LocalFrame::ecef_to_ned_position(const Vec3& r_ecef_m) const {
  return R_ned_to_ecef.transpose() * (r_ecef_m - origin_ecef_m);
}

Vec3 LocalFrame::ned_to_ecef_position(const Vec3& r_ned_m) const {
  return origin_ecef_m + R_ned_to_ecef * r_ned_m;
}

Vec3 LocalFrame::ecef_to_ned_vector(const Vec3& v_ecef) const { return R_ned_to_ecef.transpose() * v_ecef; }

Vec3 LocalFrame::ned_to_ecef_vector(const Vec3& v_ned) const { return R_ned_to_ecef * v_ned; }

}  // namespace vtvl
