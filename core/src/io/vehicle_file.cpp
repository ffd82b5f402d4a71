// Loader of the vehicle file (vtvl.vehicle/1) into VehicleParams.
#include <cmath>

#include "io/json_reader.hpp"
#include "vtvl/mass_properties.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl {

using io::JsonReader;
using io::Range;

namespace {

ServoParams read_servo(JsonReader r) {
  ServoParams s;
  s.natural_freq_hz = r.number("natural_freq_hz", Range::positive());
  s.damping_ratio = r.number("damping_ratio", Range::positive());
  r.finish();
  return s;
}

Effects read_effects(JsonReader r) {
  Effects e;
  auto take = [&](const char* name, auto&& fn) {
    if (auto o = r.optional_object(name)) {
      fn(*o);
      o->finish();
    }
  };
  take("gimbal_backlash", [&](JsonReader& o) { e.gimbal_backlash_half_width_rad = o.vec3("half_width_rad", Range::non_negative()); });
  take("mount_compliance", [&](JsonReader& o) {
    e.mount_compliance = ServoParams{o.number("natural_freq_hz", Range::positive()), o.number("damping_ratio", Range::positive())};
  });
  take("gimbal_rate_limit", [&](JsonReader& o) { e.gimbal_rate_limit_rad_s = o.number("rate_rad_s", Range::positive()); });
  take("servo_dynamics", [&](JsonReader& o) {
    e.servo_dynamics = ServoParams{o.number("natural_freq_hz", Range::positive()), o.number("damping_ratio", Range::positive())};
  });
  take("throttle_delay", [&](JsonReader& o) { e.throttle_delay_s = o.number("delay_s", Range::non_negative()); });
  take("throttle_dynamics", [&](JsonReader& o) {
    const double kc = o.number("kc", Range::positive());
    const double ke = o.number("ke", Range::positive());
    e.throttle_dynamics = Vec2(kc, ke);
  });
  take("thrust_scale", [&](JsonReader& o) { e.thrust_scale = o.number("scale", Range::positive()); });
  take("aero_drag", [&](JsonReader& o) { e.aero_drag_cda_body_m2 = o.vec3("cda_body_m2", Range::non_negative()); });
  take("cg_offset", [&](JsonReader& o) { e.cg_offset_m = o.vec3("offset_m"); });
  take("gyro_bias", [&](JsonReader& o) { e.gyro_bias_rad_s = o.vec3("bias_rad_s"); });
  take("ground_effect", [&](JsonReader& o) {
    GroundEffectParams g;
    g.gain = o.number("gain", Range::non_negative());
    g.height_scale_m = o.number("height_scale_m", Range::positive());
    e.ground_effect = g;
  });
  take("thrust_misalignment", [&](JsonReader& o) { e.thrust_misalignment_rad = o.vec2("angle_rad", Range::closed(-0.5, 0.5)); });
  take("servo_reaction_torque", [&](JsonReader& o) { e.servo_reaction_inertia_scale = o.number("inertia_scale", Range::closed(0, 100)); });
  r.finish();
  return e;
}

}  // namespace

bool Effects::any() const {
  return gimbal_backlash_half_width_rad || mount_compliance || gimbal_rate_limit_rad_s || servo_dynamics ||
         throttle_delay_s || throttle_dynamics || thrust_scale || aero_drag_cda_body_m2 || cg_offset_m ||
         gyro_bias_rad_s || ground_effect || thrust_misalignment_rad || servo_reaction_inertia_scale;
}

VehicleParams parse_vehicle_json(const std::string& json_text, const std::string& file_label) {
  const io::json doc = io::parse_json_text(json_text, file_label);
  if (!doc.is_object()) throw InputError(file_label, "", "a vehicle file must be a JSON object");
  JsonReader root(doc, file_label, "");
  io::expect_schema(root, "vtvl.vehicle/1");
  VehicleParams v;
  v.name = root.string("name");
  root.ignore("notes");
  root.ignore("provenance");

  {  // mass
    JsonReader m = root.object("mass");
    const bool has_dry = m.has("dry_kg") || m.has("cg_dry_body_m") || m.has("inertia_dry_kgm2");
    if (has_dry) {
      DryTotals d;
      d.mass_kg = m.number("dry_kg", Range::positive());
      d.cg_body_m = m.vec3("cg_dry_body_m");
      d.inertia_diag_kgm2 = m.vec3("inertia_dry_kgm2", Range::positive());
      if (m.has("dry_includes_engines") && !m.boolean("dry_includes_engines"))
        m.fail("dry_includes_engines", "only true is supported: the dry totals include the engines");
      v.dry = d;
    }
    m.ignore("dry_includes_engines");
    JsonReader s = m.object("structure");
    v.structure_mass_kg = s.number("mass_kg", Range::positive());
    v.structure_cg_body_m = s.vec3("cg_body_m");
    v.structure_inertia_kgm2 = s.mat3("inertia_about_own_cg_kgm2");
    const Mat3& J = v.structure_inertia_kgm2;
    if ((J - J.transpose()).cwiseAbs().maxCoeff() > 1e-12 * J.cwiseAbs().maxCoeff())
      s.fail("inertia_about_own_cg_kgm2", "must be symmetric");
    Eigen::SelfAdjointEigenSolver<Mat3> es(J);
    if (es.eigenvalues().minCoeff() <= 0) s.fail("inertia_about_own_cg_kgm2", "must be positive definite");
    // Triangle inequality of principal moments: a physical body satisfies it.
    const Vec3 ev = es.eigenvalues();
    if (ev(0) + ev(1) < ev(2) * (1 - 1e-9)) s.fail("inertia_about_own_cg_kgm2", "principal moments violate the triangle inequality");
    s.finish();
    m.finish();
  }

  {  // fuel
    JsonReader f = root.object("fuel");
    v.fuel_initial_kg = f.number("initial_kg", Range::non_negative());
    v.fuel_reserve_kg = f.number("reserve_kg", Range::non_negative());
    if (v.fuel_reserve_kg > v.fuel_initial_kg) f.fail("reserve_kg", "must not exceed initial_kg");
    v.fuel_drain = f.one_of("drain", {"proportional", "sequential"}) == "sequential" ? FuelDrain::sequential
                                                                                      : FuelDrain::proportional;
    double total = 0;
    for (auto& t : f.object_array("tanks")) {
      FuelTank tank;
      tank.name = t.string("name");
      tank.position_body_m = t.vec3("position_body_m");
      tank.fraction = t.number("fraction", Range::unit());
      t.finish();
      total += tank.fraction;
      v.tanks.push_back(tank);
    }
    if (std::abs(total - 1.0) > 1e-9) f.fail("tanks", "fractions must sum to 1, got " + std::to_string(total));
    f.finish();
  }

  {  // engines
    JsonReader e = root.object("engines");
    v.engine_count = e.integer("count", 1, 16);
    v.thrust_max_each_N = e.number("thrust_max_each_N", Range::positive());
    v.engine_mass_each_kg = e.number("mass_each_kg", Range::non_negative());
    v.engine_inertia_own_yy_kgm2 = e.number("inertia_own_yy_kgm2", Range::positive());
    {
      JsonReader t = e.object("throttle");
      v.throttle_kc = t.number("kc", Range::positive());
      v.throttle_ke = t.number("ke", Range::positive());
      t.finish();
    }
    {
      JsonReader ff = e.object("fuel_flow");
      v.fuel_idle_kg_s = ff.number("idle_kg_s", Range::non_negative());
      v.fuel_per_thrust_kg_per_N_s = ff.number("per_thrust_kg_per_N_s", Range::non_negative());
      ff.finish();
    }
    v.idle_throttle = e.number("idle_throttle", Range{0, 1, false, true});
    v.spool_down_time_constant_s = e.number("spool_down_time_constant_s", Range::positive());
    {
      JsonReader l = e.object("layout");
      l.one_of("kind", {"ring"});
      v.layout.radius_m = l.number("radius_m", Range::non_negative());
      v.layout.axial_position_body_m = l.number("axial_position_body_m");
      v.layout.first_angle_rad = deg2rad(l.number("first_angle_deg", Range::closed(-360, 360)));
      l.ignore("rule");
      l.finish();
    }
    if (e.has("mounts")) {
      for (auto& mt : e.object_array("mounts")) {
        EngineMount em;
        em.position_body_m = mt.vec3("position_body_m");
        em.install_euler_rad = mt.vec3("install_euler_rad", Range::closed(-4 * kPi, 4 * kPi));
        mt.finish();
        v.mounts.push_back(em);
      }
    }
    e.finish();
  }

  {  // gimbal
    JsonReader g = root.object("gimbal");
    v.gimbal_frame_inertia_yy_kgm2 = g.number("inertia_frame_yy_kgm2", Range::positive());
    JsonReader s = g.object("servo");
    v.servo[0] = read_servo(s.object("trim_x"));
    v.servo[1] = read_servo(s.object("pitch_y"));
    v.servo[2] = read_servo(s.object("yaw_z"));
    s.finish();
    v.command_limits_rad = g.vec3("command_limits_deg", Range{0, 90, true, false}) * (kPi / 180);
    JsonReader mo = g.object("motor");
    v.motor_time_constant_s = mo.number("time_constant_s", Range::non_negative());
    v.motor_rate_limit_rad_s = deg2rad(mo.number("rate_limit_deg_s", Range::positive()));
    v.motor_travel_limits_rad = mo.vec3("travel_limits_deg", Range{0, 90, true, false}) * (kPi / 180);
    for (int i = 0; i < 3; ++i)
      if (v.motor_travel_limits_rad(i) < v.command_limits_rad(i) * (1 - 1e-12))
        mo.fail("travel_limits_deg", "must be at least command_limits_deg on every axis (the motor must reach "
                                     "what the controller may command)");
    mo.finish();
    v.backlash_half_width_rad = g.vec3("backlash_half_width_deg", Range::closed(0, 45)) * (kPi / 180);
    v.mount_compliance = read_servo(g.object("mount_compliance"));
    g.ignore("inertia_frame_rule");
    g.finish();
  }

  {  // aero
    JsonReader a = root.object("aero");
    v.cda_body_m2 = a.vec3("cda_body_m2", Range::non_negative());
    v.center_of_pressure_body_m = a.vec3("center_of_pressure_body_m");
    a.one_of("air_density_model", {"isa"});
    v.air_density_isa = true;
    a.finish();
  }

  {
    JsonReader c = root.object("command_filter");
    v.command_filter_cutoff_hz = c.number("cutoff_hz", Range::positive());
    c.finish();
  }

  {  // sensors
    JsonReader s = root.object("sensors");
    SensorParams& p = v.sensors;
    p.imu_rate_hz = s.number("imu_rate_hz", Range::positive());
    p.gyro_noise_density_rad_s_sqrt_hz = s.number("gyro_noise_density_rad_s_sqrt_hz", Range::non_negative());
    p.gyro_bias_instability_rad_s = s.number("gyro_bias_instability_rad_s", Range::non_negative());
    p.accel_noise_density_m_s2_sqrt_hz = s.number("accel_noise_density_m_s2_sqrt_hz", Range::non_negative());
    p.attitude_rate_hz = s.number("attitude_rate_hz", Range::positive());
    p.attitude_noise_rad = deg2rad(s.number("attitude_noise_deg", Range::non_negative()));
    p.position_rate_hz = s.number("position_rate_hz", Range::positive());
    p.position_noise_m = s.number("position_noise_m", Range::non_negative());
    p.velocity_noise_m_s = s.number("velocity_noise_m_s", Range::non_negative());
    p.gimbal_encoder_noise_rad = deg2rad(s.number("gimbal_encoder_noise_deg", Range::non_negative()));
    p.load_cell_noise_N = s.number("load_cell_noise_N", Range::non_negative());
    {
      JsonReader a = s.object("altimeter");
      p.altimeter_rate_hz = a.number("rate_hz", Range::positive());
      p.altimeter_noise_m = a.number("noise_m", Range::non_negative());
      p.altimeter_range_min_m = a.number("range_min_m", Range::non_negative());
      p.altimeter_range_max_m = a.number("range_max_m", Range::positive());
      if (p.altimeter_range_max_m <= p.altimeter_range_min_m) a.fail("range_max_m", "must exceed range_min_m");
      p.altimeter_position_body_m = a.vec3("position_body_m");
      a.finish();
    }
    {
      JsonReader l = s.object("leg_switches");
      p.leg_switch_rate_hz = l.number("rate_hz", Range::positive());
      p.leg_switch_force_threshold_N = l.number("force_threshold_N", Range::positive());
      p.leg_switch_debounce_s = l.number("debounce_s", Range::non_negative());
      l.finish();
    }
    s.finish();
  }

  {  // landing gear
    JsonReader g = root.object("landing_gear");
    LandingGear& lg = v.landing_gear;
    lg.feet_body_m = g.vec3_list("feet_body_m", 3, kMaxFeet);
    lg.stiffness_N_m = g.number("stiffness_N_m_each", Range::positive());
    lg.damping_N_s_m = g.number("damping_N_s_m_each", Range::non_negative());
    lg.friction_coefficient = g.number("friction_coefficient", Range::closed(0, 5));
    lg.friction_slip_speed_m_s = g.number("friction_slip_speed_m_s", Range::positive());
    g.finish();
  }

  {
    JsonReader s = root.object("site");
    v.site.latitude_rad = deg2rad(s.number("latitude_deg", Range::closed(-90, 90)));
    v.site.longitude_rad = deg2rad(s.number("longitude_deg", Range::closed(-180, 360)));
    v.site.altitude_m = s.number("altitude_m", Range::closed(-500, 20000));
    s.finish();
  }

  if (auto e = root.optional_object("effects")) v.effects = read_effects(*e);
  root.finish();

  check_dry_totals(v, file_label);
  return v;
}

VehicleParams load_vehicle_file(const std::string& path) {
  return parse_vehicle_json(io::read_text_file(path), path);
}

std::vector<EngineMount> engine_mounts(const VehicleParams& v) {
  if (static_cast<int>(v.mounts.size()) == v.engine_count) return v.mounts;
  std::vector<EngineMount> out(v.engine_count);
  for (int k = 0; k < v.engine_count; ++k) {
    // Layout rule: angle a_k from body +y toward +z; the engine rolled by a_k
    // so that its own y axis points radially outward.
    const double a = v.layout.first_angle_rad + k * 2 * kPi / v.engine_count;
    out[k].position_body_m = Vec3(v.layout.axial_position_body_m, v.layout.radius_m * std::cos(a), v.layout.radius_m * std::sin(a));
    out[k].install_euler_rad = Vec3(a, 0, 0);
  }
  return out;
}

double gimbal_frame_inertia(const VehicleParams& v) {
  if (static_cast<int>(v.mounts.size()) == v.engine_count) return v.gimbal_frame_inertia_yy_kgm2;
  return v.engine_count * v.engine_mass_each_kg * v.layout.radius_m * v.layout.radius_m;
}

}  // namespace vtvl
