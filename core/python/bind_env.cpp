// Bindings for the env area: WGS-84, J2 gravity, ISA, MIL-F-8785C wind.
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "vtvl/atmosphere.hpp"
#include "vtvl/earth.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/wind.hpp"

namespace nb = nanobind;

namespace vtvl_py {

namespace {

using Array1 = nb::ndarray<nb::numpy, double, nb::ndim<1>>;

// A new numpy array of n doubles owning its buffer.
Array1 new_array(size_t n, double*& data) {
  data = new double[n == 0 ? 1 : n]();
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  return Array1(data, {n}, owner);
}

nb::object vec3_array(const vtvl::Vec3& v) {
  double* d = nullptr;
  Array1 a = new_array(3, d);
  for (int i = 0; i < 3; ++i) d[i] = v(i);
  return a.cast();
}

const char* kLabel = "wind_params";

// Reads a nested dict of the WindParams fields (the key names of
// scenario.hpp); unknown keys are errors, missing ones keep the defaults.
void check_keys(const nb::dict& d, const std::string& path, const std::set<std::string>& known) {
  for (auto [k, v] : d) {
    const std::string key = nb::cast<std::string>(k);
    if (!known.count(key)) throw vtvl::InputError(kLabel, path.empty() ? key : path + "." + key, "unknown key");
  }
}

template <class T>
void read(const nb::dict& d, const char* key, const std::string& path, T& out) {
  if (!d.contains(key)) return;
  try {
    out = nb::cast<T>(d[key]);
  } catch (const nb::cast_error&) {
    throw vtvl::InputError(kLabel, path + "." + key, "wrong type");
  }
}

void read_vec3(const nb::dict& d, const char* key, const std::string& path, vtvl::Vec3& out) {
  if (!d.contains(key)) return;
  std::vector<double> v;
  try {
    v = nb::cast<std::vector<double>>(d[key]);
  } catch (const nb::cast_error&) {
    throw vtvl::InputError(kLabel, path + "." + key, "expected 3 numbers");
  }
  if (v.size() != 3) throw vtvl::InputError(kLabel, path + "." + key, "expected 3 numbers");
  out = vtvl::Vec3(v[0], v[1], v[2]);
}

nb::dict sub(const nb::dict& d, const char* key) {
  if (!d.contains(key)) return nb::dict();
  if (!nb::isinstance<nb::dict>(d[key])) throw vtvl::InputError(kLabel, key, "expected an object");
  return nb::borrow<nb::dict>(d[key]);
}

vtvl::WindParams wind_params_from_dict(const nb::dict& d) {
  vtvl::WindParams w;
  check_keys(d, "", {"enabled", "shear", "dryden", "gust"});
  read(d, "enabled", "", w.enabled);

  const nb::dict s = sub(d, "shear");
  check_keys(s, "shear", {"reference_speed_m_s", "reference_height_m", "z0_ft", "from_direction_deg"});
  read(s, "reference_speed_m_s", "shear", w.shear.reference_speed_m_s);
  read(s, "reference_height_m", "shear", w.shear.reference_height_m);
  read(s, "z0_ft", "shear", w.shear.z0_ft);
  read(s, "from_direction_deg", "shear", w.shear.from_direction_deg);

  const nb::dict t = sub(d, "dryden");
  check_keys(t, "dryden", {"enabled", "w20_m_s", "reference_height_m", "wingspan_m", "min_height_ft",
                           "convection_speed_m_s"});
  read(t, "enabled", "dryden", w.dryden.enabled);
  read(t, "w20_m_s", "dryden", w.dryden.w20_m_s);
  read(t, "reference_height_m", "dryden", w.dryden.reference_height_m);
  read(t, "wingspan_m", "dryden", w.dryden.wingspan_m);
  read(t, "min_height_ft", "dryden", w.dryden.min_height_ft);
  read(t, "convection_speed_m_s", "dryden", w.dryden.convection_speed_m_s);

  const nb::dict g = sub(d, "gust");
  check_keys(g, "gust", {"enabled", "start_s", "length_m", "amplitude_m_s", "convection_speed_m_s"});
  read(g, "enabled", "gust", w.gust.enabled);
  read(g, "start_s", "gust", w.gust.start_s);
  read_vec3(g, "length_m", "gust", w.gust.length_m);
  read_vec3(g, "amplitude_m_s", "gust", w.gust.amplitude_m_s);
  read(g, "convection_speed_m_s", "gust", w.gust.convection_speed_m_s);
  return w;
}

vtvl::Geodetic geodetic_deg(double lat_deg, double lon_deg, double alt_m) {
  return vtvl::Geodetic{vtvl::deg2rad(lat_deg), vtvl::deg2rad(lon_deg), alt_m};
}

}  // namespace

void bind_env(nb::module_& m) {
  m.def(
      "gravity_ecef",
      [](double lat_deg, double lon_deg, double alt_m) {
        return vec3_array(vtvl::gravity_ecef(vtvl::geodetic_to_ecef(geodetic_deg(lat_deg, lon_deg, alt_m))));
      },
      nb::arg("lat_deg"), nb::arg("lon_deg"), nb::arg("alt_m"),
      "J2 gravitation + centrifugal (plumb-line gravity) in ECEF [m/s^2] at a geodetic point "
      "(WGS-84; alt_m above the ellipsoid).");

  m.def(
      "geodetic_to_ecef",
      [](double lat_deg, double lon_deg, double alt_m) {
        return vec3_array(vtvl::geodetic_to_ecef(geodetic_deg(lat_deg, lon_deg, alt_m)));
      },
      nb::arg("lat_deg"), nb::arg("lon_deg"), nb::arg("alt_m"), "WGS-84 geodetic -> ECEF position [m].");

  m.def(
      "ecef_to_geodetic",
      [](std::array<double, 3> r) {
        const vtvl::Geodetic g = vtvl::ecef_to_geodetic(vtvl::Vec3(r[0], r[1], r[2]));
        return nb::make_tuple(vtvl::rad2deg(g.latitude_rad), vtvl::rad2deg(g.longitude_rad), g.height_m);
      },
      nb::arg("r_ecef_m"), "ECEF position [m] -> (lat_deg, lon_deg, alt_m) on WGS-84.");

  m.def(
      "isa",
      [](double alt_m) {
        const vtvl::IsaState s = vtvl::isa_at_geometric(alt_m);
        nb::dict d;
        d["geopotential_altitude_m"] = s.geopotential_altitude_m;
        d["temperature_K"] = s.temperature_K;
        d["pressure_Pa"] = s.pressure_Pa;
        d["density_kg_m3"] = s.density_kg_m3;
        d["speed_of_sound_m_s"] = s.speed_of_sound_m_s;
        return d;
      },
      nb::arg("alt_m"), "International Standard Atmosphere at a geometric altitude above sea level [m].");

  m.def(
      "dryden_scales",
      [](nb::dict wind_params, double height_m) {
        const vtvl::DrydenScales s = vtvl::dryden_low_altitude_scales(wind_params_from_dict(wind_params).dryden, height_m);
        nb::dict d;
        d["height_ft"] = s.height_ft;
        d["sigma_u_m_s"] = s.sigma_u_m_s;
        d["sigma_v_m_s"] = s.sigma_v_m_s;
        d["sigma_w_m_s"] = s.sigma_w_m_s;
        d["L_u_m"] = s.L_u_m;
        d["L_v_m"] = s.L_v_m;
        d["L_w_m"] = s.L_w_m;
        return d;
      },
      nb::arg("wind_params"), nb::arg("height_m"),
      "MIL-F-8785C low-altitude Dryden intensities and scale lengths at a height above ground.");

  m.def(
      "wind_series",
      [](nb::dict wind_params, double height_m, double duration_s, double dt_s, std::uint64_t seed) {
        const vtvl::WindParams p = wind_params_from_dict(wind_params);
        if (!(dt_s > 0) || !std::isfinite(dt_s)) throw vtvl::InputError(kLabel, "dt_s", "must be > 0");
        if (!(duration_s >= 0) || !std::isfinite(duration_s))
          throw vtvl::InputError(kLabel, "duration_s", "must be >= 0");
        if (!std::isfinite(height_m)) throw vtvl::InputError(kLabel, "height_m", "must be finite");
        const double steps = std::floor(duration_s / dt_s + 1e-9);
        if (steps > 5e8) throw vtvl::InputError(kLabel, "duration_s", "too many samples");
        const size_t n = static_cast<size_t>(steps) + 1;

        const char* names[] = {"time_s",     "wind_n_m_s", "wind_e_m_s",   "wind_d_m_s",   "turb_u_m_s",
                               "turb_v_m_s", "turb_w_m_s", "turb_p_rad_s", "turb_q_rad_s", "turb_r_rad_s"};
        constexpr int kCols = 10;
        std::vector<Array1> arrays;
        double* col[kCols];
        for (int c = 0; c < kCols; ++c) arrays.push_back(new_array(n, col[c]));
        {
          vtvl::WindModel model(p, seed, 0.0);
          model.reset(seed, 0.0, height_m);  // stationary at the series' height from t = 0
          nb::gil_scoped_release release;
          for (size_t k = 0; k < n; ++k) {
            const double t = static_cast<double>(k) * dt_s;
            const vtvl::WindSample& s = model.step(t, height_m);
            col[0][k] = t;
            for (int i = 0; i < 3; ++i) {
              col[1 + i][k] = s.wind_ned_m_s(i);
              col[4 + i][k] = s.turbulence_wind_axes_m_s(i);
              col[7 + i][k] = s.turbulence_rates_rad_s(i);
            }
          }
        }
        nb::dict d;
        for (int c = 0; c < kCols; ++c) d[names[c]] = arrays[c].cast();
        return d;
      },
      nb::arg("wind_params"), nb::arg("height_m"), nb::arg("duration_s"), nb::arg("dt_s"), nb::arg("seed"),
      "MIL-F-8785C wind at a fixed height above ground, sampled at t = 0, dt, ..., duration: a dict of numpy "
      "arrays (time_s; total wind in NED; turbulence u, v, w in mean-wind axes; rotary p, q, r). wind_params "
      "is a dict {enabled, shear: {...}, dryden: {...}, gust: {...}} with the field names of vtvl::WindParams.");
}

}  // namespace vtvl_py
