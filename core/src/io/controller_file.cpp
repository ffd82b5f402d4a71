// Loader of the controller file (vtvl.controller/1).
#include <algorithm>
#include "io/json_reader.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl {

using io::JsonReader;
using io::Range;

ControllerParams parse_controller_json(const std::string& json_text, const std::string& file_label) {
  const io::json doc = io::parse_json_text(json_text, file_label);
  if (!doc.is_object()) throw InputError(file_label, "", "a controller file must be a JSON object");
  JsonReader root(doc, file_label, "");
  io::expect_schema(root, "vtvl.controller/1");
  ControllerParams c;
  c.name = root.string("name");
  root.ignore("notes");

  {
    JsonReader n = root.object("nmpc");
    NmpcConfig& m = c.nmpc;
    m.sample_time_s = n.number("sample_time_s", Range{0, 10, true, false});
    m.prediction_horizon = n.integer("prediction_horizon", 1, 200);
    m.control_horizon_blocks = n.integers("control_horizon_blocks", 1, 200);
    int sum = 0;
    for (int b : m.control_horizon_blocks) sum += b;
    if (sum > m.prediction_horizon) n.fail("control_horizon_blocks", "blocks must sum to at most prediction_horizon");
    n.ignore("control_horizon_note");
    {
      JsonReader w = n.object("weights");
      JsonReader o = w.object("output");
      m.weights.omega = o.vec3("omega", Range::non_negative());
      m.weights.position = o.vec3("position", Range::non_negative());
      m.weights.velocity = o.vec3("velocity", Range::non_negative());
      o.finish();
      JsonReader i = w.object("input");
      m.weights.input_gimbal = i.vec3("gimbal", Range::non_negative());
      m.weights.input_throttle = i.numbers("throttle", 1, Range::non_negative())[0];
      i.finish();
      JsonReader r = w.object("input_rate");
      m.weights.rate_gimbal = r.vec3("gimbal", Range::non_negative());
      m.weights.rate_throttle = r.numbers("throttle", 1, Range::non_negative())[0];
      r.finish();
      m.weights.slack = w.number("slack", Range::non_negative());
      w.finish();
    }
    {
      JsonReader o = n.object("output_constraints_soft");
      m.omega_abs_max_rad_s = o.vec3("omega_abs_max_deg_s", Range::positive()) * (kPi / 180);
      m.position_down_max_m = o.number("position_down_max_m");
      m.velocity_horizontal_abs_max_m_s = o.vec2("velocity_horizontal_abs_max_m_s", Range::positive());
      o.finish();
    }
    {
      JsonReader i = n.object("input_constraints");
      m.gimbal_abs_max_rad = i.vec3("gimbal_abs_max_deg", Range{0, 90, true, false}) * (kPi / 180);
      m.throttle_min = i.number("throttle_min_fraction_of_max", Range::unit());
      m.throttle_max = i.number("throttle_max_fraction_of_max", Range{0, 1, true, false});
      if (m.throttle_min > m.throttle_max)
        i.fail("throttle_min_fraction_of_max", "must not exceed throttle_max_fraction_of_max");
      i.finish();
    }
    n.ignore("prediction_model");
    {
      JsonReader s = n.object("solver");
      m.solver_method = s.one_of("method", {"sqp", "rti"});
      if (s.has("qp_formulation")) m.qp_formulation = s.one_of("qp_formulation", {"condensed", "sparse"});
      m.max_sqp_iterations = s.integer("max_sqp_iterations", 1, 1000);
      m.tolerance = s.number("tolerance", Range{0, 1, true, false});
      m.warm_start = s.boolean("warm_start");
      s.finish();
    }
    {
      JsonReader r = n.object("input_rate_constraints");
      m.gimbal_rate_abs_max_rad_s = r.vec3("gimbal_abs_max_deg_s", Range::positive()) * (kPi / 180);
      r.ignore("note");
      r.finish();
    }
    m.prediction_gravity_m_s2 = n.number("prediction_gravity_m_s2", Range::positive());
    m.rk4_substeps = n.integer("rk4_substeps", 1, 100);
    n.finish();
  }

  {
    JsonReader e = root.object("ekf");
    c.ekf.rate_hz = e.number("rate_hz", Range::positive());
    c.ekf.process_model_includes = e.strings("process_model_includes");
    for (size_t k = 0; k < c.ekf.process_model_includes.size(); ++k) {
      const std::string& s = c.ekf.process_model_includes[k];
      if (s != "gimbal_backlash" && s != "mount_compliance")
        throw InputError(file_label, "ekf.process_model_includes[" + std::to_string(k) + "]",
                         "must be \"gimbal_backlash\" or \"mount_compliance\", got \"" + s + "\"");
    }
    e.ignore("notes");
    e.finish();
  }

  if (auto a = root.optional_object("actuator_compensation")) {
    c.compensation.gimbal_backlash_inverse = a->boolean("gimbal_backlash_inverse");
    c.compensation.dead_zone_rad = a->number("dead_zone_deg", Range{0, 1, true, true}) * (kPi / 180);
    a->finish();
    const auto& inc = c.ekf.process_model_includes;
    if (c.compensation.gimbal_backlash_inverse && std::find(inc.begin(), inc.end(), "gimbal_backlash") == inc.end())
      throw InputError(file_label, "actuator_compensation.gimbal_backlash_inverse",
                       "needs \"gimbal_backlash\" in ekf.process_model_includes (the inverse uses the EKF's play)");
  }

  {
    JsonReader p = root.object("pid_ff_baseline");
    p.ignore("notes");
    if (p.is_null("gains")) {
      p.ignore("gains");
    } else {
      JsonReader g = p.object("gains");
      PidGains k;
      k.attitude_kp = g.vec3("attitude_kp", Range::non_negative());
      k.attitude_ki = g.vec3("attitude_ki", Range::non_negative());
      k.attitude_kd = g.vec3("attitude_kd", Range::non_negative());
      k.position_kp = g.vec3("position_kp", Range::non_negative());
      k.position_ki = g.vec3("position_ki", Range::non_negative());
      k.position_kd = g.vec3("position_kd", Range::non_negative());
      g.finish();
      c.pid_gains = k;
    }
    p.finish();
  }

  {
    JsonReader m = root.object("mission");
    MissionParams& mp = c.mission;
    m.ignore("notes");
    mp.liftoff_altimeter_m = m.number("liftoff_altimeter_m", Range::closed(0, 10));
    mp.takeoff_hover_height_m = m.number("takeoff_hover_height_m", Range::closed(0, 100));
    mp.takeoff_hover_s = m.number("takeoff_hover_s", Range::closed(0, 600));
    mp.terminal_descent_height_m = m.number("terminal_descent_height_m", Range{0, 100, true, false});
    mp.max_depth_below_target_m = m.number("max_depth_below_target_m", Range::closed(0, 10));
    mp.touchdown_leg_switches_min = m.integer("touchdown_leg_switches_min", 1, kMaxFeet);
    mp.touchdown_altimeter_max_m = m.number("touchdown_altimeter_max_m", Range::closed(0, 10));
    mp.touchdown_debounce_s = m.number("touchdown_debounce_s", Range::closed(0, 5));
    mp.touchdown_stall_speed_m_s = m.number("touchdown_stall_speed_m_s", Range::closed(0, 10));
    mp.touchdown_stall_s = m.number("touchdown_stall_s", Range::closed(0, 5));
    mp.takeoff_observer_moment_gain = m.number("takeoff_observer_moment_gain", Range{0, 1, false, true});
    mp.takeoff_observer_s = m.number("takeoff_observer_s", Range::closed(0, 600));
    mp.idle_time_s = m.number("idle_time_s", Range::closed(0, 60));
    mp.throttle_ramp_s = m.number("throttle_ramp_s", Range::closed(0, 60));
    if (mp.throttle_ramp_s > mp.idle_time_s) m.fail("throttle_ramp_s", "must not exceed idle_time_s (the ramp ends before the cut)");
    mp.abort_tilt_rad = deg2rad(m.number("abort_tilt_deg", Range{0, 180, true, false}));
    mp.abort_body_rate_rad_s = deg2rad(m.number("abort_body_rate_deg_s", Range::positive()));
    mp.abort_position_error_m = m.number("abort_position_error_m", Range::positive());
    mp.abort_action = m.one_of("abort_action", {"land_here", "hold", "cut"});
    mp.abort_cut_below_height_m = m.number("abort_cut_below_height_m", Range::closed(0, 100));
    m.finish();
  }

  root.finish();
  return c;
}

ControllerParams load_controller_file(const std::string& path) {
  return parse_controller_json(io::read_text_file(path), path);
}

}  // namespace vtvl
