// Bindings of the high-fidelity plant: an open-loop run under a command
// sequence returning sensor samples and the true state.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "bindings.hpp"
#include "vtvl/plant.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace vtvl_py {

using namespace vtvl;

namespace {

const char* kTruthColumns[] = {
    "time_s", "att_qw", "att_qx", "att_qy", "att_qz", "omega_x_rad_s", "omega_y_rad_s", "omega_z_rad_s",
    "pos_n_m", "pos_e_m", "pos_d_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s", "gimbal_x_rad", "gimbal_y_rad",
    "gimbal_z_rad", "gimbal_rate_x_rad_s", "gimbal_rate_y_rad_s", "gimbal_rate_z_rad_s", "thrust_axis_x_rad",
    "thrust_axis_y_rad", "thrust_axis_z_rad", "throttle_state", "thrust_N", "fuel_kg", "wind_n_m_s", "wind_e_m_s",
    "wind_d_m_s", "accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2", "height_m", "on_ground", "engine_on",
    "foot_load_N"};
constexpr int kTruthCols = sizeof(kTruthColumns) / sizeof(kTruthColumns[0]);

void truth_row(const PlantTruth& t, double* r) {
  int k = 0;
  r[k++] = t.t_s;
  for (int i = 0; i < 4; ++i) r[k++] = t.q_body_to_ned(i);
  for (const Vec3* v : {&t.omega_body_rad_s, &t.position_ned_m, &t.velocity_ned_m_s, &t.gimbal_rad,
                        &t.gimbal_rate_rad_s, &t.thrust_axis_rad})
    for (int i = 0; i < 3; ++i) r[k++] = (*v)(i);
  r[k++] = t.throttle_state;
  r[k++] = t.thrust_total_N;
  r[k++] = t.fuel_kg;
  for (int i = 0; i < 3; ++i) r[k++] = t.wind_ned_m_s(i);
  for (int i = 0; i < 3; ++i) r[k++] = t.specific_force_body_m_s2(i);
  r[k++] = t.height_m;
  r[k++] = t.on_ground ? 1.0 : 0.0;
  r[k++] = t.engine_on ? 1.0 : 0.0;
  r[k++] = t.foot_load_N;
}

PlantConfig config_from(const VehicleParams& v, const std::string& plant, const nb::dict& opt) {
  PlantConfig c = make_plant_config(v, plant);
  auto get_bool = [&](const char* k, bool& dst) { read_option(opt, k, dst); };
  auto get_double = [&](const char* k, double& dst) { read_option(opt, k, dst); };
  get_bool("wind", c.wind);
  get_bool("sensor_noise", c.sensor_noise);
  get_bool("gyro_bias_instability", c.gyro_bias_instability);
  get_bool("earth_rotation", c.earth_rotation);
  get_bool("j2", c.j2);
  get_bool("flat_earth", c.flat_earth);
  get_double("flat_earth_gravity_m_s2", c.flat_earth_gravity_m_s2);
  get_bool("ground", c.ground);
  get_bool("gravity", c.gravity);
  get_bool("servo_reaction_torque", c.servo_reaction_torque);
  get_double("servo_reaction_inertia_scale", c.servo_reaction_inertia_scale);
  get_double("landing_surface_height_m", c.landing_surface_height_m);
  get_double("rtol", c.rtol);
  get_double("atol", c.atol);
  if (opt.contains("cg_offset_m")) c.cg_offset_m += nb::cast<Vec3>(opt["cg_offset_m"]);
  return c;
}

}  // namespace

nb::dict sensors_to_dict(const std::vector<SensorSample>& samples) {
  nb::dict sensors;
  const char* names[] = {"imu", "attitude", "position", "encoder", "load_cell", "altimeter", "leg_contact"};
  const int widths[] = {6, 4, 6, 3, 1, 2, 2};
  static_assert(sizeof(widths) / sizeof(widths[0]) == kSensorKinds);
  for (int kind = 0; kind < kSensorKinds; ++kind) {
    long n = 0;
    for (const auto& smp : samples) n += static_cast<int>(smp.kind) == kind;
    RowMatX M(n, 1 + widths[kind]);
    long r = 0;
    for (const auto& smp : samples) {
      if (static_cast<int>(smp.kind) != kind) continue;
      M(r, 0) = smp.t_s;
      for (int j = 0; j < widths[kind]; ++j) M(r, 1 + j) = smp.v[j];
      ++r;
    }
    sensors[names[kind]] = M;
  }
  return sensors;
}

void bind_plant(nb::module_& m) {
  m.attr("plant_truth_columns") = [] {
    std::vector<std::string> v(kTruthColumns, kTruthColumns + kTruthCols);
    return v;
  }();
  m.def(
      "run_plant",
      [](const std::string& vehicle_json, const std::string& scenario_json, const std::string& plant,
         std::uint64_t seed, const std::vector<double>& t_cmd, const RowMatX& u_cmd, double t_end, double truth_dt_s,
         const nb::dict& options, const std::vector<bool>& engine_on) {
        const VehicleParams v = parse_vehicle_json(vehicle_json, "<vehicle>");
        const ScenarioParams s = parse_scenario_json(scenario_json, "<scenario>");
        if (u_cmd.cols() != kNu || u_cmd.rows() != static_cast<long>(t_cmd.size()) || t_cmd.empty())
          throw nb::value_error("u_cmd must be (len(t_cmd), 4) with at least one command");
        for (size_t k = 1; k < t_cmd.size(); ++k)
          if (!(t_cmd[k] > t_cmd[k - 1])) throw nb::value_error("command times must increase strictly");
        if (!(t_end > 0) || !(truth_dt_s > 0)) throw nb::value_error("t_end and truth_dt_s must be positive");
        if (!engine_on.empty() && engine_on.size() != t_cmd.size())
          throw nb::value_error("engine_on must be empty (engines on) or one flag per command");
        const PlantConfig cfg = config_from(v, plant, options);
        std::vector<SensorSample> samples;
        std::vector<double> truth;
        std::string status = "ok";
        ContactRecord contact;
        IntegratorStats stats;
        {
          nb::gil_scoped_release release;
          Plant p(v, s, cfg, seed);
          std::vector<double> row(kTruthCols);
          truth_row(p.truth(), row.data());
          truth.insert(truth.end(), row.begin(), row.end());
          size_t k = 0;
          long n_out = 1;
          while (p.time_s() < t_end - 1e-12) {
            while (k + 1 < t_cmd.size() && t_cmd[k + 1] <= p.time_s() + 1e-12) ++k;
            const size_t kk = t_cmd[k] <= p.time_s() + 1e-12 ? k : 0;
            const PlantCommand u{Input(u_cmd.row(static_cast<long>(kk)).transpose()),
                                 engine_on.empty() ? true : static_cast<bool>(engine_on[kk])};
            double t_next = std::min(t_end, static_cast<double>(n_out) * truth_dt_s);
            if (k + 1 < t_cmd.size()) t_next = std::min(t_next, t_cmd[k + 1]);
            const IntegratorStatus st = p.step(t_next, u, samples);
            if (st != IntegratorStatus::ok) {
              status = to_string(st);
              break;
            }
            if (p.time_s() >= static_cast<double>(n_out) * truth_dt_s - 1e-9) {
              truth_row(p.truth(), row.data());
              truth.insert(truth.end(), row.begin(), row.end());
              ++n_out;
            }
          }
          contact = p.contact();
          stats = p.integrator_stats();
        }
        nb::dict sensors = sensors_to_dict(samples);
        const long rows = static_cast<long>(truth.size() / kTruthCols);
        nb::dict d;
        d["truth"] = RowMatX(Eigen::Map<const RowMatX>(truth.data(), rows, kTruthCols));
        d["sensors"] = sensors;
        d["status"] = status;
        nb::dict c;
        c["airborne_once"] = contact.airborne_once;
        c["touchdowns"] = contact.touchdowns;
        c["touchdown_vertical_speed_m_s"] = contact.touchdown_vertical_speed_m_s;
        c["max_tilt_on_ground_rad"] = contact.max_tilt_on_ground_rad;
        c["tipped_over"] = contact.tipped_over;
        d["contact"] = c;
        d["steps_accepted"] = stats.steps_accepted;
        d["steps_rejected"] = stats.steps_rejected;
        d["rhs_evaluations"] = stats.rhs_evaluations;
        return d;
      },
      "vehicle_json"_a, "scenario_json"_a, "plant"_a, "seed"_a, "t_cmd"_a, "u_cmd"_a, "t_end"_a,
      "truth_dt_s"_a = 0.01, "options"_a = nb::dict(), "engine_on"_a = std::vector<bool>(),
      "Runs the high-fidelity plant open loop under zero-order-held commands");
}

}  // namespace vtvl_py
