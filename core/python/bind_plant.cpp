// Bindings of the high-fidelity plant: an open-loop run under a command
// sequence returning sensor samples and the true state; the parts of its
// right-hand side over whole logs (the actuator chains under a command
// series, the forces and moments at given states) and eq. 5 on arrays.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "bindings.hpp"
#include "plant/plant_parts.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/throttle_map.hpp"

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

using CArray = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;

// An (N x cols) array argument as a row-major map; ValueError naming the argument otherwise.
Eigen::Map<const RowMatX> matrix_arg(const CArray& a, const char* name, long cols) {
  if (a.ndim() != 2 || static_cast<long>(a.shape(1)) != cols)
    throw nb::value_error((std::string(name) + " must be an (N, " + std::to_string(cols) + ") array of floats, got " +
                           std::to_string(a.ndim()) + " dimension(s)" +
                           (a.ndim() == 2 ? " with " + std::to_string(a.shape(1)) + " columns" : std::string()))
                              .c_str());
  return Eigen::Map<const RowMatX>(a.data(), static_cast<long>(a.shape(0)), cols);
}

// A 1-D array argument of `n` entries (n < 0: any).
std::vector<double> vector_arg(const CArray& a, const char* name, long n) {
  if (a.ndim() != 1 || (n >= 0 && static_cast<long>(a.shape(0)) != n))
    throw nb::value_error((std::string(name) + " must be a 1-D array of " +
                           (n >= 0 ? std::to_string(n) + " floats" : std::string("floats")))
                              .c_str());
  return std::vector<double>(a.data(), a.data() + a.shape(0));
}

// 0/1 flags, one per row (none given: all on).
std::vector<bool> flags_arg(const std::optional<CArray>& a, const char* name, long n) {
  if (!a) return {};
  const std::vector<double> v = vector_arg(*a, name, n);
  std::vector<bool> out;
  for (double x : v) {
    if (x != 0.0 && x != 1.0) throw nb::value_error((std::string(name) + " must hold 0 or 1").c_str());
    out.push_back(x == 1.0);
  }
  return out;
}

// The rows of a whole-log call at plant states: the states (N, px::n), the
// wind (N, 3; none: calm) and the engine switch (N; none: on), shapes checked.
struct LogRows {
  Eigen::Map<const RowMatX> X;
  Eigen::Map<const RowMatX> W;
  std::vector<bool> on;
  long n() const { return X.rows(); }
  Vec3 wind(long k) const { return W.rows() ? Vec3(W.row(k).transpose()) : Vec3::Zero(); }
  bool engine_on(long k) const { return on.empty() || on[static_cast<size_t>(k)]; }
};
LogRows log_rows(const CArray& states_a, const std::optional<CArray>& wind_a, const std::optional<CArray>& engine_on_a) {
  const auto X = matrix_arg(states_a, "states", px::n);
  const long n = X.rows();
  const auto W = wind_a ? matrix_arg(*wind_a, "wind", 3) : Eigen::Map<const RowMatX>(nullptr, 0, 3);
  if (wind_a && W.rows() != n) throw nb::value_error("wind must have one row per row of states");
  return LogRows{X, W, flags_arg(engine_on_a, "engine_on", n)};
}

// Eq. 5 (vtvl/throttle_map.hpp) applied to a float or every entry of an array.
nb::object map_array(const nb::object& v, double (*f)(double, double), double ke) {
  if (nb::isinstance<nb::float_>(v) || nb::isinstance<nb::int_>(v)) return nb::cast(f(ke, nb::cast<double>(v)));
  const CArray a = nb::cast<CArray>(v);
  const size_t n = a.size();
  double* out = new double[n];
  for (size_t k = 0; k < n; ++k) out[k] = f(ke, a.data()[k]);
  nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  std::vector<size_t> shape(a.ndim());
  for (size_t d = 0; d < a.ndim(); ++d) shape[d] = a.shape(d);
  return nb::ndarray<nb::numpy, double>(out, a.ndim(), shape.data(), owner).cast();
}

const char* kActuatorColumns[] = {
    "cmd_filtered_gimbal_x_rad", "cmd_filtered_gimbal_y_rad", "cmd_filtered_gimbal_z_rad", "cmd_filtered_throttle",
    "motor_x_rad", "motor_y_rad", "motor_z_rad", "play_x_rad", "play_y_rad", "play_z_rad",
    "gimbal_x_rad", "gimbal_y_rad", "gimbal_z_rad", "gimbal_rate_x_rad_s", "gimbal_rate_y_rad_s", "gimbal_rate_z_rad_s",
    "thrust_axis_x_rad", "thrust_axis_y_rad", "thrust_axis_z_rad", "thrust_axis_rate_x_rad_s",
    "thrust_axis_rate_y_rad_s", "thrust_axis_rate_z_rad_s", "throttle_state", "throttle_state_rate"};
constexpr int kActuatorCols = sizeof(kActuatorColumns) / sizeof(kActuatorColumns[0]);
static_assert(kActuatorCols == px::fuel - px::cmd);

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

  m.def("effective_throttle", [](double ke, const nb::object& xi) {
    return map_array(xi, [](double k, double x) { return effective_throttle(k, x); }, ke);
  }, "ke"_a, "xi"_a, "sigma(xi) of eq. 5, floored at 0 (vtvl/throttle_map.hpp), of a float or an array");
  m.def("throttle_state_for", [](double ke, const nb::object& sigma) {
    return map_array(sigma, [](double k, double s) { return throttle_state_for(k, s); }, ke);
  }, "ke"_a, "sigma"_a, "xi with sigma(xi) = sigma (eq. 5), sigma taken within [0, 1], of a float or an array");

  {
    nb::dict layout;  // the plant state vector's blocks: name -> first index (vtvl/plant.hpp, namespace px)
    const std::pair<const char*, int> blocks[] = {
        {"q", px::q}, {"omega_i", px::omega_i}, {"dr", px::dr}, {"v", px::v}, {"cmd", px::cmd},
        {"motor", px::motor}, {"play", px::play}, {"gimbal", px::gimbal}, {"gimbal_rate", px::gimbal_rate},
        {"flex", px::flex}, {"flex_rate", px::flex_rate}, {"throttle", px::throttle},
        {"throttle_rate", px::throttle_rate}, {"fuel", px::fuel}, {"n", px::n}};
    for (const auto& b : blocks) layout[b.first] = b.second;
    m.attr("plant_state_layout") = layout;
  }
  m.attr("plant_actuator_columns") = std::vector<std::string>(kActuatorColumns, kActuatorColumns + kActuatorCols);
  m.def(
      "plant_actuator_chain",
      [](const std::string& vehicle_json, const std::string& plant, const CArray& t_cmd_a, const CArray& u_cmd_a,
         const CArray& t_out_a, double sigma0, const CArray& gimbal0_a, const nb::dict& options,
         const std::optional<CArray>& engine_on_a) {
        const VehicleParams v = parse_vehicle_json(vehicle_json, "<vehicle>");
        const PlantConfig cfg = config_from(v, plant, options);
        const std::vector<double> t_cmd = vector_arg(t_cmd_a, "t_cmd", -1);
        const auto U = matrix_arg(u_cmd_a, "u_cmd", kNu);
        if (U.rows() != static_cast<long>(t_cmd.size()) || t_cmd.empty())
          throw nb::value_error("u_cmd must have one row per entry of t_cmd, at least one");
        const std::vector<double> t_out = vector_arg(t_out_a, "t_out", -1);
        const std::vector<double> g0 = vector_arg(gimbal0_a, "gimbal0", 3);
        const std::vector<bool> on = flags_arg(engine_on_a, "engine_on", static_cast<long>(t_cmd.size()));
        std::vector<Input> u(t_cmd.size());
        for (size_t k = 0; k < u.size(); ++k) u[k] = U.row(static_cast<long>(k)).transpose();
        std::vector<VecX> xs;
        {
          nb::gil_scoped_release release;
          try {
            xs = plant_parts::actuator_chain(v, cfg, t_cmd, u, on, Vec3(g0[0], g0[1], g0[2]), sigma0, t_out);
          } catch (const std::invalid_argument& e) {
            nb::gil_scoped_acquire gil;
            throw nb::value_error(e.what());
          }
        }
        RowMatX out(static_cast<long>(xs.size()), kActuatorCols);
        for (size_t k = 0; k < xs.size(); ++k)
          out.row(static_cast<long>(k)) = xs[k].segment<kActuatorCols>(px::cmd).transpose();
        return out;
      },
      "vehicle_json"_a, "plant"_a, "t_cmd"_a, "u_cmd"_a, "t_out"_a, "sigma0"_a, "gimbal0"_a,
      "options"_a = nb::dict(), "engine_on"_a = nb::none(),
      "The plant's actuator chains alone under zero-order-held commands (u_cmd (N, 4) from t_cmd), from rest at "
      "gimbal0 and the steady throttle ratio sigma0: an (len(t_out), 24) array, columns plant_actuator_columns");

  m.def(
      "plant_forces",
      [](const std::string& vehicle_json, const std::string& scenario_json, const std::string& plant,
         const CArray& states_a, const std::optional<CArray>& wind_a, const std::optional<CArray>& engine_on_a,
         const nb::dict& options, const std::string& frame) {
        const VehicleParams v = parse_vehicle_json(vehicle_json, "<vehicle>");
        const ScenarioParams s = parse_scenario_json(scenario_json, "<scenario>");
        const PlantConfig cfg = config_from(v, plant, options);
        if (frame != "ecef" && frame != "ned")
          throw nb::value_error(("frame must be \"ecef\" or \"ned\", got \"" + frame + "\"").c_str());
        const bool ned = frame == "ned";
        const LogRows rows = log_rows(states_a, wind_a, engine_on_a);
        const long n = rows.n();
        const int feet = static_cast<int>(v.landing_gear.feet_body_m.size());
        RowMatX F(n, 3), M(n, 3), C(n, 3), CM(n, 3), FN(n, feet), S(n, 5), A(n, 3), SF(n, 3), H(n, 3), HD(n, 3),
            JJ(n, 9);
        {
          nb::gil_scoped_release release;
          const Plant p(v, s, cfg, 0);
          const Mat3 R_ne = p.frame().R_ned_to_ecef;
          for (long k = 0; k < n; ++k) {
            VecX x = rows.X.row(k).transpose();
            if (ned) {  // the dr and v blocks hold the NED position from the site and the NED velocity
              x.segment<3>(px::dr) = R_ne * Vec3(x.segment<3>(px::dr));
              x.segment<3>(px::v) = R_ne * Vec3(x.segment<3>(px::v));
            }
            const PlantForces f = p.forces_at(x, rows.wind(k), rows.engine_on(k));
            F.row(k) = f.force_body.transpose();
            M.row(k) = f.moment_body.transpose();
            C.row(k) = f.contact_ned.transpose();
            CM.row(k) = f.contact_moment_body.transpose();
            for (int j = 0; j < feet; ++j) FN(k, j) = f.foot_normal_N[static_cast<size_t>(j)];
            S.row(k) << f.thrust_each, f.fuel_flow, f.height, f.contact ? 1.0 : 0.0, f.mass_kg;
            A.row(k) = f.angular_acceleration_body.transpose();
            SF.row(k) = f.specific_force_body.transpose();
            H.row(k) = f.servo_reaction_momentum_body.transpose();
            HD.row(k) = f.servo_reaction_momentum_rate_body.transpose();
            for (int i = 0; i < 3; ++i)
              for (int j = 0; j < 3; ++j) JJ(k, 3 * i + j) = f.inertia_kgm2(i, j);
          }
        }
        nb::dict d;
        d["force_body_N"] = F;
        d["moment_body_Nm"] = M;
        d["contact_ned_N"] = C;
        d["contact_moment_body_Nm"] = CM;
        d["foot_normal_N"] = FN;
        d["thrust_each_N"] = Eigen::VectorXd(S.col(0));
        d["fuel_flow_kg_s"] = Eigen::VectorXd(S.col(1));
        d["height_m"] = Eigen::VectorXd(S.col(2));
        d["contact"] = Eigen::VectorXd(S.col(3));
        d["mass_kg"] = Eigen::VectorXd(S.col(4));
        d["angular_acceleration_body_rad_s2"] = A;
        d["specific_force_body_m_s2"] = SF;
        d["servo_reaction_momentum_body_Nms"] = H;
        d["servo_reaction_momentum_rate_body_Nm"] = HD;
        d["inertia_kgm2"] = JJ;
        return d;
      },
      "vehicle_json"_a, "scenario_json"_a, "plant"_a, "states"_a,
      "wind"_a = nb::none(), "engine_on"_a = nb::none(), "options"_a = nb::dict(), "frame"_a = "ecef",
      "The plant's forces and moments at each row of states (N, 38; the plant state layout) with the wind (N, 3; "
      "empty: calm) and engine switch (N; empty: on), the ground under the scenario's initial state: a dict of arrays "
      "(also the rigid body's angular acceleration J^-1 (M - w x J w) and specific force, mass, inertia (N, 9 "
      "row-major) and the servo reaction's h_g and (dh_g/dt)_body). frame=\"ned\": the states' dr and v blocks "
      "hold the NED position from the site and the NED velocity (converted with the site's frame)");

  m.def(
      "plant_sensors",
      [](const std::string& vehicle_json, const std::string& scenario_json, const std::string& plant,
         const CArray& states_a, const std::optional<CArray>& wind_a, const std::optional<CArray>& engine_on_a,
         const nb::dict& options) {
        const VehicleParams v = parse_vehicle_json(vehicle_json, "<vehicle>");
        const ScenarioParams s = parse_scenario_json(scenario_json, "<scenario>");
        const PlantConfig cfg = config_from(v, plant, options);
        const LogRows rows = log_rows(states_a, wind_a, engine_on_a);
        const long n = rows.n();
        const int feet = static_cast<int>(v.landing_gear.feet_body_m.size());
        RowMatX G(n, 3), A(n, 3), E(n, 3), Q(n, 4), P(n, 3), V(n, 3), L(n, feet);
        Eigen::VectorXd LC(n), ALT(n), FLAG(n);
        {
          nb::gil_scoped_release release;
          const Plant p(v, s, cfg, 0);
          for (long k = 0; k < n; ++k) {
            const PlantSensorReadings r = p.sensors_at(rows.X.row(k).transpose(), rows.wind(k), rows.engine_on(k));
            G.row(k) = r.gyro_rad_s.transpose();
            A.row(k) = r.accel_m_s2.transpose();
            E.row(k) = r.encoder_rad.transpose();
            Q.row(k) = r.attitude.transpose();
            P.row(k) = r.position_m.transpose();
            V.row(k) = r.velocity_m_s.transpose();
            for (int j = 0; j < feet; ++j) L(k, j) = r.leg_switch_raw[static_cast<size_t>(j)] ? 1.0 : 0.0;
            LC(k) = r.load_cell_N;
            ALT(k) = r.altimeter_m;
            FLAG(k) = r.altimeter_flag;
          }
        }
        nb::dict d;
        d["gyro_rad_s"] = G;
        d["accel_m_s2"] = A;
        d["encoder_rad"] = E;
        d["load_cell_N"] = LC;
        d["attitude"] = Q;
        d["position_m"] = P;
        d["velocity_m_s"] = V;
        d["height_agl_m"] = ALT;
        d["altimeter_flag"] = FLAG;
        d["leg_switch_raw"] = L;
        return d;
      },
      "vehicle_json"_a, "scenario_json"_a, "plant"_a, "states"_a,
      "wind"_a = nb::none(), "engine_on"_a = nb::none(), "options"_a = nb::dict(),
      "The sensors' noise-free readings at each row of states (the sensor models of the plant's samples): gyro "
      "(with the configured fixed bias), accelerometer (specific force), encoder, load cell (thrust per engine), "
      "attitude, position from the initial one, velocity, the altimeter's reading and flag (1 valid, -1 too close, "
      "0 too far) and each leg switch undebounced: a dict of arrays");
}

}  // namespace vtvl_py
