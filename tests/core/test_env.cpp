// env module: WGS-84, J2 gravity, NED frames, ISA, MIL-F-8785C wind.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "vtvl/atmosphere.hpp"
#include "vtvl/earth.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/wind.hpp"

using namespace vtvl;

namespace {

constexpr double kSiteLatDeg = 35.1595;
constexpr double kSiteLonDeg = 126.8526;
constexpr double kSiteAltM = 50.0;

Geodetic geo_deg(double lat_deg, double lon_deg, double h_m) {
  return Geodetic{deg2rad(lat_deg), deg2rad(lon_deg), h_m};
}

// WGS-84 normal gravity written out (NIMA TR8350.2 eq. 4-1 Somigliana and
// eq. 4-3 for the height), independently of the library's constants.
double normal_gravity(double lat_deg, double h_m) {
  const double a = 6378137.0, f = 1.0 / 298.257223563, gm = 3.986004418e14, w = 7.292115e-5;
  const double b = a * (1 - f);
  const double e2 = f * (2 - f);
  const double s2 = std::pow(std::sin(lat_deg * M_PI / 180.0), 2);
  const double g0 = 9.7803253359 * (1 + 0.00193185265241 * s2) / std::sqrt(1 - e2 * s2);
  const double m = w * w * a * a * b / gm;
  return g0 * (1 - 2.0 / a * (1 + f + m - 2 * f * s2) * h_m + 3.0 * h_m * h_m / (a * a));
}

double rel(double x, double ref) { return std::abs(x - ref) / std::abs(ref); }

}  // namespace

// ---------------------------------------------------------------- gravity --

TEST(EnvGravity, MagnitudeMatchesSomiglianaNormalGravity) {
  struct P {
    double lat, lon, h;
  };
  const std::vector<P> pts = {{0, 0, 0},     {0, 100, 0},   {90, 0, 0},   {-90, 0, 0},
                              {45, 10, 0},   {-45, -70, 0}, {kSiteLatDeg, kSiteLonDeg, kSiteAltM},
                              {60, 30, 1000}, {89.9, 5, 0}};
  for (const P& p : pts) {
    const Vec3 g = gravity_ecef(geodetic_to_ecef(geo_deg(p.lat, p.lon, p.h)));
    EXPECT_LT(rel(g.norm(), normal_gravity(p.lat, p.h)), 1e-4) << "lat " << p.lat << " h " << p.h;
  }
  // The poles feel no centrifugal term; gravity is larger there.
  const double ge = gravity_ecef(geodetic_to_ecef(geo_deg(0, 0, 0))).norm();
  const double gp = gravity_ecef(geodetic_to_ecef(geo_deg(90, 0, 0))).norm();
  EXPECT_NEAR(ge, 9.7803253359, 9.78e-4);
  EXPECT_NEAR(gp, 9.8321849378, 9.83e-4);
}

TEST(EnvGravity, PointsAlongTheEllipsoidNormal) {
  // A plumb line hangs along the geodetic down (to the J2 model's few
  // arc-seconds: the normal field has higher zonal terms).
  for (double lat : {0.0, 20.0, kSiteLatDeg, 45.0, 70.0, -30.0}) {
    const Geodetic g = geo_deg(lat, kSiteLonDeg, kSiteAltM);
    const Vec3 down = rotation_ecef_to_ned(g.latitude_rad, g.longitude_rad).row(2).transpose();
    const Vec3 gv = gravity_ecef(geodetic_to_ecef(g));
    EXPECT_LT(std::acos(std::min(1.0, gv.normalized().dot(down))), 5e-5) << lat;
  }
}

TEST(EnvGravity, CentrifugalIsMinusOmegaCrossOmegaCrossR) {
  const Vec3 r = geodetic_to_ecef(geo_deg(kSiteLatDeg, kSiteLonDeg, kSiteAltM));
  const Vec3 w = earth_rate_ecef_rad_s();
  EXPECT_LT((centrifugal_ecef(r) - (-w.cross(w.cross(r)))).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(w.z(), 7.292115e-5);
  // Far from the Earth the J2 term fades: point-mass gravitation.
  const Vec3 far(4e8, 1e8, 3e8);
  EXPECT_LT(rel(gravitation_j2_ecef(far).norm(), 3.986004418e14 / far.squaredNorm()), 1e-8);
}

// ------------------------------------------------------- geodetic / ECEF --

TEST(EnvWgs84, ForwardConversionKnownPoints) {
  Vec3 r = geodetic_to_ecef(geo_deg(0, 0, 0));
  EXPECT_NEAR(r.x(), 6378137.0, 1e-6);
  EXPECT_NEAR(r.y(), 0.0, 1e-6);
  EXPECT_NEAR(r.z(), 0.0, 1e-6);
  r = geodetic_to_ecef(geo_deg(90, 0, 100));
  EXPECT_NEAR(r.z(), 6356752.314245 + 100.0, 1e-5);
  EXPECT_NEAR(std::hypot(r.x(), r.y()), 0.0, 1e-6);
}

TEST(EnvWgs84, RoundTripWithinOneMillimetre) {
  const std::vector<double> lats = {kSiteLatDeg, 89.0, -89.0, 89.9, -89.9, 89.999, 0.0, 45.0, -60.0, 90.0, -90.0};
  const std::vector<double> lons = {kSiteLonDeg, 0.0, -179.5, 63.0};
  const std::vector<double> alts = {-400.0, 0.0, kSiteAltM, 3000.0, 1e5, 1e6};
  for (double lat : lats)
    for (double lon : lons)
      for (double h : alts) {
        const Geodetic g = geo_deg(lat, lon, h);
        const Vec3 r = geodetic_to_ecef(g);
        const Geodetic back = ecef_to_geodetic(r);
        const Vec3 r2 = geodetic_to_ecef(back);
        EXPECT_LT((r2 - r).norm(), 1e-3) << lat << " " << lon << " " << h;
        EXPECT_NEAR(back.height_m, h, 1e-3) << lat << " " << lon << " " << h;
        // Latitude error as a distance on the ground.
        EXPECT_NEAR((back.latitude_rad - g.latitude_rad) * 6.4e6, 0.0, 1e-3) << lat << " " << lon << " " << h;
        if (std::abs(lat) < 90.0) {
          EXPECT_NEAR(std::remainder(back.longitude_rad - g.longitude_rad, 2 * kPi) * r.head<2>().norm(), 0.0, 1e-3);
        }
      }
}

TEST(EnvWgs84, NedFrameIsOrthonormalAndDownIsMinusUp) {
  for (double lat : {kSiteLatDeg, 0.0, 89.9, -89.9, -45.0})
    for (double lon : {kSiteLonDeg, -120.0, 0.0}) {
      const double phi = deg2rad(lat), lam = deg2rad(lon);
      const Mat3 r = rotation_ecef_to_ned(phi, lam);
      EXPECT_LT((r * r.transpose() - Mat3::Identity()).norm(), 1e-14);
      EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
      const Vec3 up(std::cos(phi) * std::cos(lam), std::cos(phi) * std::sin(lam), std::sin(phi));
      EXPECT_LT((r.row(2).transpose() + up).norm(), 1e-14);
      // North is the direction of increasing latitude, east of increasing longitude.
      const Vec3 dn = geodetic_to_ecef(Geodetic{phi + 1e-7, lam, 0}) - geodetic_to_ecef(Geodetic{phi - 1e-7, lam, 0});
      EXPECT_GT(dn.normalized().dot(r.row(0).transpose()), 1 - 1e-9);
      const Vec3 de = geodetic_to_ecef(Geodetic{phi, lam + 1e-7, 0}) - geodetic_to_ecef(Geodetic{phi, lam - 1e-7, 0});
      EXPECT_GT(de.normalized().dot(r.row(1).transpose()), 1 - 1e-9);
    }
}

TEST(EnvWgs84, LocalFrameConversions) {
  const LocalFrame f = make_local_frame(geo_deg(kSiteLatDeg, kSiteLonDeg, kSiteAltM));
  EXPECT_LT(f.ecef_to_ned_position(f.origin_ecef_m).norm(), 1e-9);
  const Vec3 p_ned(12.5, -3.0, -3.0);
  const Vec3 r = f.ned_to_ecef_position(p_ned);
  EXPECT_LT((f.ecef_to_ned_position(r) - p_ned).norm(), 1e-8);
  const Vec3 v(1.0, 2.0, -0.5);
  EXPECT_LT((f.ecef_to_ned_vector(f.ned_to_ecef_vector(v)) - v).norm(), 1e-14);
  // 3 m up (NED z = -3) is 3 m of geodetic height.
  EXPECT_NEAR(ecef_to_geodetic(f.ned_to_ecef_position(Vec3(0, 0, -3))).height_m, kSiteAltM + 3.0, 1e-6);
}

// -------------------------------------------------------------------- ISA --

TEST(EnvIsa, MatchesTabulatedValues) {
  struct Row {
    double H_m, T_K, p_Pa, rho;
  };
  // US Standard Atmosphere 1976 / ICAO, geopotential altitude.
  const std::vector<Row> rows = {
      {0, 288.15, 101325.0, 1.2250},       {1000, 281.65, 89874.6, 1.11164},
      {5000, 255.65, 54019.9, 0.736116},   {11000, 216.65, 22632.1, 0.36392},
      {20000, 216.65, 5474.89, 0.088035},  {32000, 228.65, 868.019, 0.013225},
      {47000, 270.65, 110.906, 0.00142753}};
  for (const Row& r : rows) {
    const IsaState s = isa_at_geopotential(r.H_m);
    EXPECT_NEAR(s.temperature_K, r.T_K, 1e-9) << r.H_m;
    EXPECT_LT(rel(s.pressure_Pa, r.p_Pa), 2e-5) << r.H_m;
    EXPECT_LT(rel(s.density_kg_m3, r.rho), 2e-4) << r.H_m;
  }
  EXPECT_NEAR(isa_at_geopotential(0).speed_of_sound_m_s, 340.294, 1e-3);
  // Geometric 11 km is 11019 m' below: H = r0 h / (r0 + h).
  EXPECT_NEAR(geopotential_altitude_m(11000.0), 6356766.0 * 11000.0 / (6356766.0 + 11000.0), 1e-9);
  EXPECT_LT(rel(isa_density_kg_m3(11019.1), 0.36392), 2e-4);
  // Continuous across the layer bases.
  for (double hb : {11000.0, 20000.0, 32000.0, 47000.0})
    EXPECT_LT(rel(isa_at_geopotential(hb - 1e-6).pressure_Pa, isa_at_geopotential(hb + 1e-6).pressure_Pa), 1e-6);
}

// ------------------------------------------------------------------ shear --

TEST(EnvWind, ShearProfileEqualsFormula) {
  WindShear s;
  s.reference_speed_m_s = 1.0;
  s.reference_height_m = 6.0;
  s.z0_ft = 0.15;
  s.from_direction_deg = 270.0;
  const double z0 = 0.15 * 0.3048;
  for (double h : {0.05, 0.1, 0.5, 1.0, 3.0, 6.0, 10.0, 50.0}) {
    const double expected = 1.0 * std::log(h / z0) / std::log(6.0 / z0);
    EXPECT_NEAR(shear_speed_m_s(s, h), expected, 1e-12) << h;
    const Vec3 w = shear_wind_ned_m_s(s, h);  // from the west: toward the east
    EXPECT_NEAR(w.x(), 0.0, 1e-12);
    EXPECT_NEAR(w.y(), expected, 1e-12);
    EXPECT_EQ(w.z(), 0.0);
  }
  EXPECT_EQ(shear_speed_m_s(s, 0.04), 0.0);
  EXPECT_EQ(shear_speed_m_s(s, 0.0), 0.0);
  EXPECT_EQ(shear_speed_m_s(s, -1.0), 0.0);
  EXPECT_NEAR(shear_speed_m_s(s, 6.0), 1.0, 1e-12);
  s.from_direction_deg = 0.0;  // from the north: toward the south
  EXPECT_NEAR(shear_wind_ned_m_s(s, 6.0).x(), -1.0, 1e-12);
  s.from_direction_deg = 45.0;  // from the north-east
  const Vec3 w = shear_wind_ned_m_s(s, 6.0);
  EXPECT_NEAR(w.x(), -std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(w.y(), -std::sqrt(0.5), 1e-12);
}

TEST(EnvWind, MeanWindAxesAreRightHanded) {
  for (double d : {0.0, 45.0, 270.0, 123.0}) {
    const Mat3 r = mean_wind_axes_to_ned(deg2rad(d));
    EXPECT_LT((r * r.transpose() - Mat3::Identity()).norm(), 1e-14);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
    EXPECT_EQ(r(2, 2), 1.0);  // w is down
  }
  const Mat3 r = mean_wind_axes_to_ned(deg2rad(270.0));
  EXPECT_NEAR(r(1, 0), 1.0, 1e-12);   // u toward the east
  EXPECT_NEAR(r(0, 1), -1.0, 1e-12);  // v toward the south (right, looking downwind)
}

// ------------------------------------------------------------------- gust --

TEST(EnvWind, GustShapeEqualsFormula) {
  GustParams g;
  g.start_s = 20.0;
  g.length_m = Vec3(120, 120, 80);
  g.amplitude_m_s = Vec3(3.6, 3.0, 3.0);
  g.convection_speed_m_s = 5.0;
  for (double t : {0.0, 19.999, 20.0, 21.0, 25.0, 32.0, 35.9, 36.0, 40.0, 43.9, 44.0, 50.0, 100.0}) {
    const Vec3 v = gust_ned_m_s(g, t);
    for (int i = 0; i < 3; ++i) {
      const double dm = g.length_m(i), vm = g.amplitude_m_s(i);
      const double x = 5.0 * (t - 20.0);
      double expected;
      if (t < 20.0)
        expected = 0;
      else if (x <= dm)
        expected = vm / 2 * (1 - std::cos(M_PI * x / dm));
      else
        expected = vm;
      EXPECT_NEAR(v(i), expected, 1e-12) << "t " << t << " axis " << i;
    }
  }
  EXPECT_NEAR(gust_ned_m_s(g, 20.0 + 8.0).z(), 1.5, 1e-12);   // half-way up the 80 m gust
  EXPECT_NEAR(gust_ned_m_s(g, 20.0 + 24.0).x(), 3.6, 1e-12);  // top of the 120 m gust
}

// ----------------------------------------------------------------- Dryden --

TEST(EnvDryden, LowAltitudeScalesEqualFormula) {
  DrydenParams p;
  p.w20_m_s = 5.0;
  p.min_height_ft = 10.0;
  for (double h_m : {3.0, 10.0, 50.0, 200.0}) {
    const DrydenScales s = dryden_low_altitude_scales(p, h_m);
    const double h = std::max(h_m / 0.3048, 10.0);
    const double sw = 0.1 * 5.0;
    EXPECT_NEAR(s.height_ft, h, 1e-12);
    EXPECT_NEAR(s.sigma_w_m_s, sw, 1e-15);
    EXPECT_NEAR(s.sigma_u_m_s, sw / std::pow(0.177 + 0.000823 * h, 0.4), 1e-12);
    EXPECT_NEAR(s.sigma_v_m_s, s.sigma_u_m_s, 0);
    EXPECT_NEAR(s.L_w_m, h * 0.3048, 1e-12);
    EXPECT_NEAR(s.L_u_m, h / std::pow(0.177 + 0.000823 * h, 1.2) * 0.3048, 1e-9);
    EXPECT_NEAR(s.L_v_m, s.L_u_m, 0);
  }
}

namespace {
struct Moments {
  double sd[6] = {0, 0, 0, 0, 0, 0};  // u, v, w, p, q, r
};

// Pooled standard deviations over `seeds` runs of `duration` at `dt`.
Moments pooled_sd(const DrydenParams& p, double height_m, int seeds, double duration_s, double dt_s) {
  double sum[6] = {0}, sum2[6] = {0};
  long n = 0;
  const long steps = static_cast<long>(duration_s / dt_s);
  for (int s = 0; s < seeds; ++s) {
    DrydenTurbulence t(p, 1000 + s);
    t.set_height_m(height_m);
    for (long k = 0; k < steps; ++k) {
      const TurbulenceSample& x = t.step(dt_s);
      for (int i = 0; i < 3; ++i) {
        sum[i] += x.velocity_m_s(i);
        sum2[i] += x.velocity_m_s(i) * x.velocity_m_s(i);
        sum[3 + i] += x.rates_rad_s(i);
        sum2[3 + i] += x.rates_rad_s(i) * x.rates_rad_s(i);
      }
      ++n;
    }
  }
  Moments m;
  for (int i = 0; i < 6; ++i) m.sd[i] = std::sqrt(sum2[i] / n - (sum[i] / n) * (sum[i] / n));
  return m;
}
}  // namespace

TEST(EnvDryden, SampleSigmasMatchFormulaAtThreeMetres) {
  DrydenParams p;  // W20 = 5 m/s, V = 5 m/s, b = 1 m, floor 10 ft
  const DrydenScales s = dryden_low_altitude_scales(p, 3.0);
  // 20 seeds x 2000 s: the relative error of the u sigma (T_u = 4.6 s) is ~0.8 %.
  const Moments m = pooled_sd(p, 3.0, 20, 2000.0, 0.1);
  EXPECT_NEAR(m.sd[0] / s.sigma_u_m_s, 1.0, 0.05);
  EXPECT_NEAR(m.sd[1] / s.sigma_v_m_s, 1.0, 0.05);
  EXPECT_NEAR(m.sd[2] / s.sigma_w_m_s, 1.0, 0.05);
  // The exact discretisation keeps the variance for a coarse step too.
  const Moments c = pooled_sd(p, 3.0, 20, 2000.0, 0.5);
  EXPECT_NEAR(c.sd[0] / s.sigma_u_m_s, 1.0, 0.05);
  EXPECT_NEAR(c.sd[1] / s.sigma_v_m_s, 1.0, 0.05);
  EXPECT_NEAR(c.sd[2] / s.sigma_w_m_s, 1.0, 0.05);
  // The rotary components: p's variance in closed form,
  // sigma_p^2 = sigma_w^2 0.8 (pi/(4b))^(1/3) / L_w^(2/3) * pi^2 / (8 b) (the
  // first-order spectrum's integral), and q, r finite and non-zero.
  const double b = p.wingspan_m;
  const double sp = s.sigma_w_m_s * std::sqrt(0.8 * std::cbrt(M_PI / (4 * b)) / std::pow(s.L_w_m, 2.0 / 3.0) * M_PI * M_PI / (8 * b));
  EXPECT_NEAR(m.sd[3] / sp, 1.0, 0.05);
  EXPECT_GT(m.sd[4], 0.0);
  EXPECT_GT(m.sd[5], 0.0);
  EXPECT_TRUE(std::isfinite(m.sd[4]) && std::isfinite(m.sd[5]));
}

TEST(EnvDryden, SameSeedBitIdenticalDifferentSeedsDiffer) {
  DrydenParams p;
  auto run = [&](std::uint64_t seed) {
    DrydenTurbulence t(p, seed);
    std::vector<double> out;
    for (int k = 0; k < 2000; ++k) {
      t.set_height_m(1.0 + 0.01 * k);  // a climbing vehicle: re-discretised each step
      const TurbulenceSample& x = t.step(0.01);
      for (int i = 0; i < 3; ++i) out.push_back(x.velocity_m_s(i));
      for (int i = 0; i < 3; ++i) out.push_back(x.rates_rad_s(i));
    }
    return out;
  };
  const std::vector<double> a = run(42), b = run(42), c = run(43);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0);
  int same = 0;
  for (size_t i = 0; i < a.size(); ++i) same += (a[i] == c[i]);
  EXPECT_EQ(same, 0);
  // reset(seed) replays the series.
  DrydenTurbulence t(p, 7);
  const double first = t.step(0.01).velocity_m_s.x();
  t.step(0.01);
  t.reset(7);
  EXPECT_EQ(t.step(0.01).velocity_m_s.x(), first);
}

TEST(EnvDryden, NormalSourceIsStandardNormal) {
  NormalSource n(123);
  double s = 0, s2 = 0;
  const int N = 200000;
  for (int i = 0; i < N; ++i) {
    const double x = n.next();
    s += x;
    s2 += x * x;
  }
  EXPECT_NEAR(s / N, 0.0, 0.01);
  EXPECT_NEAR(s2 / N, 1.0, 0.01);
}

TEST(EnvDryden, RejectsBadParameters) {
  DrydenParams p;
  p.convection_speed_m_s = 0;
  EXPECT_THROW(DrydenTurbulence t(p), InputError);
  DrydenParams q;
  DrydenTurbulence t(q);
  EXPECT_THROW(t.step(-0.1), InputError);
  EXPECT_EQ(&t.step(0.0), &t.current());
}

// ------------------------------------------------------------------ model --

TEST(EnvWind, ModelCombinesComponentsAndRespectsFlags) {
  WindParams w;  // defaults = the paper's scenario
  WindModel m(w, 5);
  DrydenTurbulence ref(w.dryden, 5);
  const Mat3 r = mean_wind_axes_to_ned(deg2rad(270.0));
  for (int k = 1; k <= 300; ++k) {
    const double t = 0.1 * k;
    const WindSample& s = m.step(t, 3.0);
    const TurbulenceSample& x = ref.step(0.1, 3.0);
    EXPECT_EQ(s.turbulence_wind_axes_m_s, x.velocity_m_s);
    EXPECT_EQ(s.turbulence_rates_rad_s, x.rates_rad_s);
    EXPECT_LT((s.turbulence_ned_m_s - r * x.velocity_m_s).norm(), 1e-14);
    EXPECT_LT((s.shear_ned_m_s - shear_wind_ned_m_s(w.shear, 3.0)).norm(), 1e-15);
    EXPECT_LT((s.gust_ned_m_s - gust_ned_m_s(w.gust, t)).norm(), 1e-15);
    EXPECT_LT((s.wind_ned_m_s - (s.shear_ned_m_s + s.gust_ned_m_s + s.turbulence_ned_m_s)).norm(), 1e-14);
    // evaluate() holds the turbulence.
    const WindSample e = m.evaluate(t + 0.05, 3.5);
    EXPECT_EQ(e.turbulence_ned_m_s, s.turbulence_ned_m_s);
    EXPECT_LT((e.gust_ned_m_s - gust_ned_m_s(w.gust, t + 0.05)).norm(), 1e-15);
  }
  EXPECT_THROW(m.step(1.0, 3.0), InputError);  // back in time

  WindParams calm = w;
  calm.enabled = false;
  WindModel mc(calm, 5);
  EXPECT_EQ(mc.step(25.0, 3.0).wind_ned_m_s, Vec3::Zero());

  WindParams nt = w;
  nt.dryden.enabled = false;
  nt.dryden.convection_speed_m_s = 0;  // not used when disabled
  nt.gust.enabled = false;
  WindModel mn(nt, 5);
  const WindSample& s = mn.step(25.0, 3.0);
  EXPECT_EQ(s.turbulence_ned_m_s, Vec3::Zero());
  EXPECT_EQ(s.turbulence_rates_rad_s, Vec3::Zero());
  EXPECT_EQ(s.gust_ned_m_s, Vec3::Zero());
  EXPECT_LT((s.wind_ned_m_s - shear_wind_ned_m_s(w.shear, 3.0)).norm(), 1e-15);
}
