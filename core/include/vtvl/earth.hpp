// The Earth of the high-fidelity plant: WGS-84 ellipsoid (NIMA TR8350.2),
// geodetic <-> ECEF, the local NED frame at a site, J2 gravitation and the
// gravity a plumb line feels (gravitation + centrifugal) in ECEF.
#pragma once
#include "vtvl/types.hpp"

namespace vtvl {

namespace wgs84 {
constexpr double kSemiMajorAxis_m = 6378137.0;                    // a [m]
constexpr double kInverseFlattening = 298.257223563;              // 1/f [-]
constexpr double kFlattening = 1.0 / kInverseFlattening;          // f [-]
constexpr double kSemiMinorAxis_m = kSemiMajorAxis_m * (1.0 - kFlattening);  // b = a (1 - f) [m]
constexpr double kEccentricitySq = kFlattening * (2.0 - kFlattening);        // e^2 = f (2 - f) [-]
constexpr double kSecondEccentricitySq = kEccentricitySq / (1.0 - kEccentricitySq);  // e'^2 [-]
constexpr double kGm_m3_s2 = 3.986004418e14;                      // GM incl. atmosphere [m^3/s^2]
constexpr double kEarthRate_rad_s = 7.292115e-5;                  // omega, Earth rotation rate [rad/s]
// J2 = -sqrt(5) * C20bar, C20bar = -4.84166774985e-4 (WGS-84 / EGM96 tide-free) [-]
constexpr double kJ2 = 1.08262982131e-3;
// Normal gravity (Somigliana, TR8350.2 eq. 4-1): at the equator [m/s^2] and its k [-].
constexpr double kNormalGravityEquator_m_s2 = 9.7803253359;
constexpr double kSomiglianaK = 0.00193185265241;
}  // namespace wgs84

// A point given by geodetic coordinates on the WGS-84 ellipsoid.
struct Geodetic {
  double latitude_rad = 0;   // geodetic latitude phi, north positive [rad]
  double longitude_rad = 0;  // longitude lambda, east positive [rad]
  double height_m = 0;       // height above the ellipsoid h [m]
};

// Prime-vertical radius of curvature N(phi) = a / sqrt(1 - e^2 sin^2 phi) [m].
double prime_vertical_radius_m(double latitude_rad);

// Geodetic -> ECEF (closed form, TR8350.2 eq. 4-14) [m].
Vec3 geodetic_to_ecef(const Geodetic& g);

// ECEF -> geodetic: Heikkinen's closed form followed by one Newton refinement
// of the latitude; better than 1e-9 m everywhere outside ~50 km of the centre.
Geodetic ecef_to_geodetic(const Vec3& r_ecef_m);

// Rotation taking ECEF components to NED components at a geodetic point.
Mat3 rotation_ecef_to_ned(double latitude_rad, double longitude_rad);

// The local NED frame of a site: the origin of the outputs in local NED.
struct LocalFrame {
  Geodetic origin;                            // the site's geodetic coordinates
  Vec3 origin_ecef_m = Vec3::Zero();          // the site in ECEF [m]
  Mat3 R_ned_to_ecef = Mat3::Identity();      // columns: N, E, D unit vectors in ECEF [-]

  // NED position relative to the origin of an ECEF position [m].
  Vec3 ecef_to_ned_position(const Vec3& r_ecef_m) const;
  // ECEF position of a NED position relative to the origin [m].
  Vec3 ned_to_ecef_position(const Vec3& r_ned_m) const;
  // A free vector (velocity, force, ...) from ECEF to NED components.
  Vec3 ecef_to_ned_vector(const Vec3& v_ecef) const;
  // A free vector from NED to ECEF components.
  Vec3 ned_to_ecef_vector(const Vec3& v_ned) const;
};

// The local frame at a site.
LocalFrame make_local_frame(const Geodetic& site);

// J2 gravitation (point mass + J2 zonal term) in ECEF at r_ecef [m/s^2].
Vec3 gravitation_j2_ecef(const Vec3& r_ecef_m);

// Centrifugal acceleration -omega x (omega x r) of the rotating ECEF frame [m/s^2].
Vec3 centrifugal_ecef(const Vec3& r_ecef_m);

// Gravity as a plumb line at rest on the Earth feels it: gravitation_j2 +
// centrifugal, in ECEF [m/s^2]. Its magnitude is close to normal gravity.
Vec3 gravity_ecef(const Vec3& r_ecef_m);

// The Earth's rotation vector in ECEF (0, 0, omega) [rad/s].
inline Vec3 earth_rate_ecef_rad_s() { return Vec3(0, 0, wgs84::kEarthRate_rad_s); }

}  // namespace vtvl
