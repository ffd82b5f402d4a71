// Loader of the scenario file (vtvl.scenario/1), and the Table 3 reference.
#include <algorithm>
#include <cmath>

#include "io/json_reader.hpp"
#include "vtvl/scenario.hpp"

namespace vtvl {

using io::JsonReader;
using io::Range;

Vec3 Reference::position(double t) const {
  if (waypoints.empty()) return Vec3::Zero();
  if (t <= waypoints.front().t_s) return waypoints.front().position_ned_m;
  // The first waypoint at or after t (binary search: plans have thousands).
  const auto it = std::lower_bound(waypoints.begin(), waypoints.end(), t,
                                   [](const Waypoint& w, double x) { return w.t_s < x; });
  if (it == waypoints.end()) return waypoints.back().position_ned_m;  // held after the last waypoint
  const Waypoint& b = *it;
  const Waypoint& a = *(it - 1);
  const double s = (t - a.t_s) / (b.t_s - a.t_s);
  return a.position_ned_m + s * (b.position_ned_m - a.position_ned_m);
}

Vec3 Reference::velocity(double t) const {
  if (waypoints.size() < 2 || t < waypoints.front().t_s) return Vec3::Zero();
  const auto it = std::upper_bound(waypoints.begin(), waypoints.end(), t,
                                   [](double x, const Waypoint& w) { return x < w.t_s; });
  if (it == waypoints.end()) return Vec3::Zero();
  const Waypoint& b = *it;
  const Waypoint& a = *(it - 1);
  return (b.position_ned_m - a.position_ned_m) / (b.t_s - a.t_s);
}

ScenarioParams parse_scenario_json(const std::string& json_text, const std::string& file_label) {
  const io::json doc = io::parse_json_text(json_text, file_label);
  if (!doc.is_object()) throw InputError(file_label, "", "a scenario file must be a JSON object");
  JsonReader root(doc, file_label, "");
  io::expect_schema(root, "vtvl.scenario/1");
  ScenarioParams s;
  s.name = root.string("name");
  root.ignore("notes");
  s.duration_s = root.number("duration_s", Range{0, 3600, true, false});

  {
    JsonReader r = root.object("reference");
    r.ignore("interpolation");
    double t_prev = -1;
    for (auto& w : r.object_array("waypoints")) {
      Waypoint wp;
      wp.t_s = w.number("t_s", Range::non_negative());
      if (!(wp.t_s > t_prev)) w.fail("t_s", "waypoint times must increase strictly");
      t_prev = wp.t_s;
      wp.position_ned_m = w.vec3("position_ned_m");
      w.finish();
      s.reference.waypoints.push_back(wp);
    }
    JsonReader ft = r.object("flight_test");
    s.landing.max_speed_m_s = ft.number("max_speed_m_s", Range{0, 50, true, false});
    s.landing.max_acceleration_m_s2 = ft.number("max_acceleration_m_s2", Range{0, 50, true, false});
    ft.finish();
    r.finish();
  }

  {
    JsonReader r = root.object("initial_state");
    InitialState& i = s.initial_state;
    i.position_ned_m = r.vec3("position_ned_m");
    i.velocity_ned_m_s = r.vec3("velocity_ned_m_s");
    auto q = r.numbers("quaternion_body_to_ned", 4, Range::closed(-1.0000001, 1.0000001));
    Vec4 qv(q[0], q[1], q[2], q[3]);
    if (std::abs(qv.norm() - 1.0) > 1e-5) r.fail("quaternion_body_to_ned", "must be a unit quaternion (norm within 1e-5 of 1)");
    i.quaternion_body_to_ned = qv.normalized();
    r.ignore("quaternion_note");
    i.omega_body_rad_s = r.vec3("omega_body_rad_s");
    i.gimbal_rad = r.vec3("gimbal_rad", Range::closed(-1, 1));
    if (r.has("throttle_state") && doc["initial_state"]["throttle_state"].is_string()) {
      r.one_of("throttle_state", {"hover trim"});
      i.throttle_hover_trim = true;
    } else {
      i.throttle_hover_trim = false;
      i.throttle_state = r.number("throttle_state", Range::unit());
    }
    r.finish();
  }

  {
    JsonReader r = root.object("simulation");
    r.one_of("integrator", {"Dormand-Prince 5(4) with adaptive step"});
    s.simulation.relative_tolerance = r.number("relative_tolerance", Range{0, 0.1, true, false});
    s.simulation.absolute_tolerance = r.number("absolute_tolerance", Range{0, 1, true, false});
    r.ignore("frame");
    s.simulation.controller_rate_hz = r.number("controller_rate_hz", Range{0, 1000, true, false});
    r.ignore("flat_earth_gravity");
    r.finish();
  }

  {
    JsonReader r = root.object("wind");
    WindParams& w = s.wind;
    r.one_of("standard", {"MIL-F-8785C"});
    w.enabled = r.boolean_or("enabled", true);
    {
      JsonReader h = r.object("shear");
      w.shear.reference_speed_m_s = h.number("reference_speed_m_s", Range::non_negative());
      w.shear.reference_height_m = h.number("reference_height_m", Range::positive());
      w.shear.z0_ft = h.number("z0_ft", Range::positive());
      w.shear.from_direction_deg = h.number("from_direction_deg", Range::closed(-360, 360));
      h.ignore("enabled");
      h.finish();
    }
    {
      JsonReader d = r.object("dryden");
      w.dryden.enabled = d.boolean_or("enabled", true);
      if (!d.boolean("low_altitude")) d.fail("low_altitude", "only the low-altitude form is implemented");
      w.dryden.w20_m_s = d.number("w20_m_s", Range::non_negative());
      w.dryden.reference_height_m = d.number("reference_height_m", Range::positive());
      w.dryden.wingspan_m = d.number("wingspan_m", Range::positive());
      w.dryden.min_height_ft = d.number("min_height_ft", Range::positive());
      w.dryden.convection_speed_m_s = d.number("convection_speed_m_s", Range::positive());
      d.ignore("convection_note");
      d.finish();
    }
    {
      JsonReader g = r.object("gust");
      w.gust.enabled = g.boolean_or("enabled", true);
      w.gust.start_s = g.number("start_s", Range::non_negative());
      w.gust.length_m = g.vec3("length_m", Range::positive());
      w.gust.amplitude_m_s = g.vec3("amplitude_m_s");
      g.one_of("axes", {"NED"});
      w.gust.convection_speed_m_s = g.number("convection_speed_m_s", Range::positive());
      g.ignore("shape");
      g.finish();
    }
    r.finish();
  }

  {
    JsonReader r = root.object("disturbances");
    r.ignore("sensor_noise");
    s.disturbances.gimbal_backlash_half_width_rad = r.vec3("gimbal_backlash_half_width_deg", Range::closed(0, 45)) * (kPi / 180);
    s.disturbances.cg_offset_bounds_m = r.vec3("cg_offset_bounds_m", Range::non_negative());
    s.disturbances.landing_pad_height_bound_m = r.number("landing_pad_height_bound_m", Range::closed(0, 1));
    r.ignore("seeds");
    r.finish();
  }

  {
    JsonReader r = root.object("scenarios");
    const io::json& cases = doc["scenarios"];
    for (auto it = cases.begin(); it != cases.end(); ++it) {
      JsonReader c = r.object(it.key());
      ScenarioCase sc;
      sc.plant = c.one_of("plant", {"ideal", "mismatch"});
      sc.weights = c.string("weights");
      sc.description = c.string_or("description", "");
      if (c.has("controller")) sc.controller = c.one_of("controller", {"nmpc", "pid"});
      sc.controller_file = c.string_or("controller_file", "");
      if (sc.weights == "optimized" && sc.controller_file.empty())
        c.fail("controller_file", "a scenario with optimized weights must name its tuned controller file");
      if (c.has("nmpc_prediction_includes")) {
        sc.nmpc_prediction_includes = c.strings("nmpc_prediction_includes");
        for (size_t k = 0; k < sc.nmpc_prediction_includes.size(); ++k)
          if (sc.nmpc_prediction_includes[k] != "gimbal_backlash")
            throw InputError(file_label, c.key_path("nmpc_prediction_includes") + "[" + std::to_string(k) + "]",
                             "must be \"gimbal_backlash\"");
      }
      if (c.has("ekf_process_model_includes")) {
        std::vector<std::string> inc = c.strings("ekf_process_model_includes");
        for (size_t k = 0; k < inc.size(); ++k)
          if (inc[k] != "gimbal_backlash" && inc[k] != "mount_compliance")
            throw InputError(file_label, c.key_path("ekf_process_model_includes") + "[" + std::to_string(k) + "]",
                             "must be \"gimbal_backlash\" or \"mount_compliance\", got \"" + inc[k] + "\"");
        sc.ekf_process_model_includes = inc;
      }
      c.finish();
      s.cases[it.key()] = sc;
    }
    if (s.cases.empty()) root.fail("scenarios", "must name at least one scenario");
    r.finish();
  }

  {
    JsonReader r = root.object("metrics");  // documentation of the metrics: free text per metric
    const io::json& m = doc["metrics"];
    for (auto it = m.begin(); it != m.end(); ++it) {
      if (!it.value().is_string()) r.fail(it.key(), "must be a string describing the metric");
      r.ignore(it.key());
    }
    r.finish();
  }

  {
    JsonReader r = root.object("landing");
    s.landing.mode = r.one_of("mode", {"flight_test", "paper_compat"});
    s.landing.terminal_descent_speed_m_s = r.number("terminal_descent_speed_m_s", Range{0, 5, true, false});
    if (s.landing.terminal_descent_speed_m_s > s.landing.max_speed_m_s)
      r.fail("terminal_descent_speed_m_s", "must not exceed reference.flight_test.max_speed_m_s");
    s.landing.pad_height_m = r.number("pad_height_m", Range::closed(-10, 10));
    s.stability.touchdown_max_vertical_speed_m_s = r.number("touchdown_max_vertical_speed_m_s", Range::positive());
    r.finish();
  }

  {
    JsonReader r = root.object("stability");
    r.ignore("note");
    s.stability.max_tilt_rad = deg2rad(r.number("max_tilt_deg", Range{0, 180, true, false}));
    s.stability.max_body_rate_rad_s = deg2rad(r.number("max_body_rate_deg_s", Range::positive()));
    s.stability.max_position_error_m = r.number("max_position_error_m", Range::positive());
    if (!r.boolean("finite_state")) r.fail("finite_state", "must be true: a non-finite state is always unstable");
    s.stability.touchdown_max_vertical_speed_m_s = r.number("touchdown_max_vertical_speed_m_s", Range::positive());
    r.finish();
  }

  root.finish();
  return s;
}

ScenarioParams load_scenario_file(const std::string& path) {
  return parse_scenario_json(io::read_text_file(path), path);
}

}  // namespace vtvl
