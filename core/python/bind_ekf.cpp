// Bindings of the EKF: a replay of sensor samples (in the layout run_plant
// returns) under a zero-order-held command sequence, giving the estimate at
// each update.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>

#include "bindings.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/ekf.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace vtvl_py {

using namespace vtvl;

namespace {

const char* kSensorNames[] = {"imu", "attitude", "position", "encoder", "load_cell"};
const int kSensorWidths[] = {6, 4, 6, 3, 1};

// Sensor arrays (time in column 0) merged into one time-ordered list; at equal
// times in the order the plant emits them (imu, encoder, load cell, attitude, position).
std::vector<SensorSample> merge_samples(const nb::dict& sensors) {
  std::vector<SensorSample> out;
  for (int kind = 0; kind < 5; ++kind) {
    if (!sensors.contains(kSensorNames[kind])) continue;
    const RowMatX M = nb::cast<RowMatX>(sensors[kSensorNames[kind]]);
    if (M.rows() > 0 && M.cols() != 1 + kSensorWidths[kind])
      throw nb::value_error((std::string("sensors['") + kSensorNames[kind] + "'] must have " +
                             std::to_string(1 + kSensorWidths[kind]) + " columns").c_str());
    for (long r = 0; r < M.rows(); ++r) {
      SensorSample s;
      s.t_s = M(r, 0);
      s.kind = static_cast<SensorKind>(kind);
      for (int j = 0; j < kSensorWidths[kind]; ++j) s.v[j] = M(r, 1 + j);
      out.push_back(s);
    }
  }
  const int order[] = {0, 3, 4, 1, 2};  // rank of each kind at equal times
  std::stable_sort(out.begin(), out.end(), [&](const SensorSample& a, const SensorSample& b) {
    if (a.t_s != b.t_s) return a.t_s < b.t_s;
    return order[static_cast<int>(a.kind)] < order[static_cast<int>(b.kind)];
  });
  return out;
}

EkfSettings settings_from(const ControllerParams& c, const nb::dict& opt) {
  EkfSettings s = ekf_settings(c.ekf);
  auto get_bool = [&](const char* k, bool& dst) {
    if (opt.contains(k)) dst = nb::cast<bool>(opt[k]);
  };
  auto get_double = [&](const char* k, double& dst) {
    if (opt.contains(k)) dst = nb::cast<double>(opt[k]);
  };
  get_bool("model_backlash", s.model_backlash);
  get_bool("model_motor", s.model_motor);
  get_bool("model_compliance", s.model_compliance);
  get_bool("use_encoders", s.use_encoders);
  get_bool("use_load_cell", s.use_load_cell);
  get_bool("earth_rotation", s.earth_rotation);
  get_double("gravity_override_m_s2", s.gravity_override_m_s2);
  get_double("backlash_smoothing_rad", s.backlash_smoothing_rad);
  get_double("nis_gate_z", s.nis_gate_z);
  return s;
}

}  // namespace

void bind_ekf(nb::module_& m) {
  m.def(
      "run_ekf",
      [](const std::string& vehicle_json, const std::string& controller_json, const nb::dict& sensors,
         const std::vector<double>& t_cmd, const RowMatX& u_cmd, const Eigen::VectorXd& x0, double t_end,
         const nb::dict& options) {
        const VehicleParams v = parse_vehicle_json(vehicle_json, "<vehicle>");
        const ControllerParams c = parse_controller_json(controller_json, "<controller>");
        if (u_cmd.cols() != kNu || u_cmd.rows() != static_cast<long>(t_cmd.size()) || t_cmd.empty())
          throw nb::value_error("u_cmd must be (len(t_cmd), 4) with at least one command");
        for (size_t k = 1; k < t_cmd.size(); ++k)
          if (!(t_cmd[k] > t_cmd[k - 1])) throw nb::value_error("command times must increase strictly");
        if (x0.size() != kNx) throw nb::value_error("x0 must have 21 entries");
        if (!(t_end > 0)) throw nb::value_error("t_end must be positive");
        const EkfSettings s = settings_from(c, options);
        const std::vector<SensorSample> all = merge_samples(sensors);
        Eigen::Vector3d bias0 = Eigen::Vector3d::Zero();
        if (options.contains("gyro_bias_rad_s")) bias0 = nb::cast<Eigen::Vector3d>(options["gyro_bias_rad_s"]);
        const double dt = 1.0 / s.rate_hz;
        std::vector<double> rows;
        const int cols = 1 + kNx + 3 + ie::n + 3;  // t, state, bias, covariance diagonal, mass, nis, nis_dof
        long n_rows = 0;
        EkfInfo info;
        {
          nb::gil_scoped_release release;
          Ekf ekf;
          ekf.setup(v, s);
          ekf.reset(0.0, State(x0), bias0);
          std::vector<SensorSample> batch;
          std::vector<EkfCommand> cmds;
          size_t i = 0;
          for (long k = 1; ekf.time_s() < t_end - 1e-12; ++k) {
            const double t0 = ekf.time_s(), t1 = std::min(t_end, static_cast<double>(k) * dt);
            batch.clear();
            while (i < all.size() && all[i].t_s <= t1 + 1e-9) batch.push_back(all[i++]);
            // Commands in force over (t0, t1]: the one held at t0 and any switching inside.
            cmds.clear();
            size_t j = 0;
            while (j + 1 < t_cmd.size() && t_cmd[j + 1] <= t0 + 1e-12) ++j;
            cmds.push_back(EkfCommand{t0, Input(u_cmd.row(static_cast<long>(j)).transpose())});
            for (size_t q = j + 1; q < t_cmd.size() && t_cmd[q] < t1 - 1e-12; ++q)
              cmds.push_back(EkfCommand{t_cmd[q], Input(u_cmd.row(static_cast<long>(q)).transpose())});
            ekf.update(t1, batch, cmds);
            const State& x = ekf.state();
            const EkfCovariance P = ekf.covariance();
            rows.push_back(ekf.time_s());
            for (int r = 0; r < kNx; ++r) rows.push_back(x(r));
            for (int r = 0; r < 3; ++r) rows.push_back(ekf.gyro_bias_rad_s()(r));
            for (int r = 0; r < ie::n; ++r) rows.push_back(P(r, r));
            rows.push_back(ekf.mass_kg());
            rows.push_back(ekf.info().nis);
            rows.push_back(ekf.info().nis_dof);
            ++n_rows;
          }
          info = ekf.info();
        }
        const RowMatX M = Eigen::Map<const RowMatX>(rows.data(), n_rows, cols);
        nb::dict d;
        d["time_s"] = Eigen::VectorXd(M.col(0));
        d["state"] = RowMatX(M.middleCols(1, kNx));
        d["gyro_bias_rad_s"] = RowMatX(M.middleCols(1 + kNx, 3));
        d["covariance_diagonal"] = RowMatX(M.middleCols(1 + kNx + 3, ie::n));
        d["mass_kg"] = Eigen::VectorXd(M.col(1 + kNx + 3 + ie::n));
        d["nis"] = Eigen::VectorXd(M.col(2 + kNx + 3 + ie::n));
        d["nis_dof"] = Eigen::VectorXd(M.col(3 + kNx + 3 + ie::n));
        nb::dict c_out;
        c_out["imu_samples"] = info.imu_samples;
        c_out["attitude_accepted"] = info.attitude_accepted;
        c_out["attitude_rejected"] = info.attitude_rejected;
        c_out["position_accepted"] = info.position_accepted;
        c_out["position_rejected"] = info.position_rejected;
        c_out["encoder_accepted"] = info.encoder_accepted;
        c_out["encoder_rejected"] = info.encoder_rejected;
        c_out["load_cell_accepted"] = info.load_cell_accepted;
        c_out["load_cell_rejected"] = info.load_cell_rejected;
        c_out["forced_accepts"] = info.forced_accepts;
        c_out["non_finite_samples"] = info.non_finite_samples;
        c_out["late_samples"] = info.late_samples;
        c_out["covariance_repairs"] = info.covariance_repairs;
        d["counters"] = c_out;
        d["status"] = std::string(to_string(info.status));
        return d;
      },
      "vehicle_json"_a, "controller_json"_a, "sensors"_a, "t_cmd"_a, "u_cmd"_a, "x0"_a, "t_end"_a,
      "options"_a = nb::dict(),
      "Replays sensor samples (run_plant's 'sensors' layout) through the EKF at the controller rate under "
      "zero-order-held commands; returns the estimate after each update");
}

}  // namespace vtvl_py
