// Bindings of the closed loop: one flight or a Monte Carlo batch on C++
// threads with the GIL released.
#include <cmath>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "bindings.hpp"
#include "vtvl/closed_loop.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/scenario_case.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace vtvl_py {

using namespace vtvl;

namespace {

nb::dict metrics_dict(const ClosedLoopMetrics& m) {
  nb::dict d;
  d["landing_error_xy_m"] = m.landing_error_xy_m;
  d["fuel_used_kg"] = m.fuel_used_kg;
  d["rms_position_error_m"] = m.rms_position_error_m;
  d["stable"] = m.stable;
  d["reason"] = m.reason;
  d["fuel_used_fraction"] = m.fuel_used_fraction;
  d["min_fuel_kg"] = m.min_fuel_kg;
  d["max_tilt_deg"] = m.max_tilt_deg;
  d["peak_gimbal_x_deg"] = m.peak_gimbal_deg[0];
  d["peak_gimbal_y_deg"] = m.peak_gimbal_deg[1];
  d["peak_gimbal_z_deg"] = m.peak_gimbal_deg[2];
  d["max_body_rate_deg_s"] = m.max_body_rate_deg_s;
  d["max_position_error_m"] = m.max_position_error_m;
  d["touchdown_speed_m_s"] = m.touchdown_speed_m_s;
  d["final_vertical_speed_m_s"] = m.final_vertical_speed_m_s;
  d["qp_iterations_median"] = m.qp_iterations_median;
  d["qp_iterations_p99"] = m.qp_iterations_p99;
  d["sqp_iterations_median"] = m.sqp_iterations_median;
  d["sqp_iterations_p99"] = m.sqp_iterations_p99;
  d["solve_time_median_s"] = m.solve_time_median_s;
  d["solve_time_p99_s"] = m.solve_time_p99_s;
  d["controller_failures"] = m.controller_failures;
  d["t_end_s"] = m.t_end_s;
  d["cg_offset_x_m"] = m.cg_offset_m(0);
  d["cg_offset_y_m"] = m.cg_offset_m(1);
  d["cg_offset_z_m"] = m.cg_offset_m(2);
  d["landing_pad_height_m"] = m.landing_pad_height_m;
  d["landing_mode"] = m.landing_mode;
  if (m.landing_mode == "flight_test") {
    // NaN where a flight never reached the event (no touchdown, no cut): None in Python.
    auto num = [&](const char* k, double v) { d[k] = std::isfinite(v) ? nb::cast(v) : nb::none(); };
    d["touched_down"] = m.touched_down;
    num("touchdown_time_s", m.touchdown_time_s);
    num("touchdown_error_xy_m", m.touchdown_error_xy_m);
    num("touchdown_n_m", m.touchdown_n_m);
    num("touchdown_e_m", m.touchdown_e_m);
    num("rest_error_xy_m", m.rest_error_xy_m);
    num("touchdown_v_down_m_s", m.touchdown_v_down_m_s);
    num("touchdown_v_horizontal_m_s", m.touchdown_v_horizontal_m_s);
    num("touchdown_tilt_deg", m.touchdown_tilt_deg);
    num("touchdown_body_rate_deg_s", m.touchdown_body_rate_deg_s);
    num("detection_delay_s", m.detection_delay_s);
    num("max_body_rate_after_cut_deg_s", m.max_body_rate_after_cut_deg_s);
    d["tipped"] = m.tipped;
    d["takeoff_excursion_xy_m"] = m.takeoff_excursion_xy_m;
    num("fuel_to_touchdown_kg", m.fuel_to_touchdown_kg);
    num("fuel_to_engines_off_kg", m.fuel_to_engines_off_kg);
    num("fuel_excess_over_hover_kg", m.fuel_excess_over_hover_kg);
    num("engines_off_time_s", m.engines_off_time_s);
    d["final_phase"] = m.final_phase;
    d["abort_reason"] = m.abort_reason;
  }
  return d;
}

nb::dict case_dict(const ScenarioCaseEffects& e) {
  nb::dict d;
  d["label"] = e.label;
  d["plant"] = e.plant;
  d["controller"] = e.controller;
  d["weights"] = e.weights;
  d["controller_file"] = e.controller_file;
  d["nmpc_prediction_backlash"] = e.nmpc_prediction_backlash;
  d["ekf_process_model_includes"] = e.ekf_process_model_includes;
  d["backlash_inverse_allowed"] = e.backlash_inverse_allowed;
  return d;
}

}  // namespace

ClosedLoopConfig closed_loop_config(const VehicleParams& v, ControllerParams& c, const ScenarioParams& s,
                                    const std::string& plant, const std::string& controller,
                                    const std::string& estimator, const std::string& nmpc_method, double compute_delay_s,
                                    bool measured_delay, bool draw_cg_offset, const nb::dict& plant_options,
                                    const std::string& scenario_case) {
  ClosedLoopConfig cfg;
  if (!scenario_case.empty()) {  // the case configures the flight; explicit plant / controller override it
    const ScenarioCaseEffects e = resolve_scenario_case(s, scenario_case);
    c = controller_for_case(c, e);
    configure_for_case(cfg, v, e);
  } else if (plant.empty()) {
    throw InputError("", "plant", "name a plant (\"ideal\" | \"mismatch\") or a scenario_case");
  }
  if (!controller.empty()) cfg.controller = controller;
  if (!plant.empty()) cfg.plant = make_plant_config(v, plant);
  cfg.estimator = estimator;
  cfg.nmpc_method = nmpc_method;
  read_option(plant_options, "wind", cfg.plant.wind);
  read_option(plant_options, "sensor_noise", cfg.plant.sensor_noise);
  read_option(plant_options, "servo_reaction_torque", cfg.plant.servo_reaction_torque);
  cfg.compute_delay_s = compute_delay_s;
  cfg.measured_delay = measured_delay;
  cfg.draw_cg_offset = draw_cg_offset;
  read_option(plant_options, "disturbance_observer", cfg.disturbance_observer);
  read_option(plant_options, "keep_sensors", cfg.keep_sensors);
  read_option(plant_options, "draw_landing_pad_height", cfg.draw_landing_pad_height);
  read_option(plant_options, "landing_mode", cfg.landing_mode);
  if (plant_options.contains("gimbal_excitation_rad"))
    cfg.gimbal_excitation_rad = nb::cast<vtvl::Vec3>(plant_options["gimbal_excitation_rad"]);
  read_option(plant_options, "gimbal_excitation_start_s", cfg.gimbal_excitation_start_s);
  read_option(plant_options, "nmpc_prediction_backlash", cfg.nmpc_prediction_backlash);
  read_option(plant_options, "nmpc_prediction_backlash_smoothing", cfg.nmpc_prediction_backlash_smoothing);
  return cfg;
}

nb::dict closed_loop_result_dict(const ClosedLoopResult& r, std::uint64_t seed, bool keep_sensors) {
  nb::dict d;
  d["seed"] = seed;
  d["metrics"] = metrics_dict(r.metrics);
  d["columns"] = r.columns;
  const long cols = static_cast<long>(r.columns.size());
  const long rows = cols ? static_cast<long>(r.trajectory.size()) / cols : 0;
  d["trajectory"] = RowMatX(Eigen::Map<const RowMatX>(r.trajectory.data(), rows, cols));
  d["qp_iterations"] = r.qp_iterations;
  d["sqp_iterations"] = r.sqp_iterations;
  d["solve_time_s"] = r.solve_time_s;
  nb::list events;
  for (const auto& e : r.mission_events) events.append(nb::make_tuple(e.first, e.second));
  d["mission_events"] = events;
  if (keep_sensors) {
    d["sensors"] = sensors_to_dict(r.sensors);
    RowMatX C(static_cast<long>(r.commands.size()), 5);
    for (size_t k = 0; k < r.commands.size(); ++k) {
      C(static_cast<long>(k), 0) = r.command_times_s[k];
      for (int j = 0; j < 4; ++j) C(static_cast<long>(k), 1 + j) = r.commands[k](j);
    }
    d["commands"] = C;
    RowMatX U(static_cast<long>(r.controller_commands.size()), 4);
    for (size_t k = 0; k < r.controller_commands.size(); ++k)
      U.row(static_cast<long>(k)) = r.controller_commands[k].transpose();
    d["controller_commands"] = U;
    d["engine_on_times_s"] = r.engine_on_times_s;
    std::vector<int> states(r.engine_on_states.begin(), r.engine_on_states.end());
    d["engine_on_states"] = states;
  }
  return d;
}

void bind_sim(nb::module_& m) {
  m.def(
      "scenario_case",
      [](const std::string& scenario_json, const std::string& label, const std::string& file_label) {
        return case_dict(resolve_scenario_case(parse_scenario_json(scenario_json, file_label), label, file_label));
      },
      "scenario_json"_a, "label"_a, "file_label"_a = "<scenario>",
      "What the scenario label means (vtvl/scenario_case.hpp): plant, controller, weights, controller_file "
      "(relative to the scenario file; '' = the controller given), nmpc_prediction_backlash, "
      "ekf_process_model_includes (None: the controller file's), backlash_inverse_allowed");
  m.def(
      "scenario_case_controller",
      [](const std::string& controller_json, const std::string& scenario_json, const std::string& label) {
        const ScenarioParams s = parse_scenario_json(scenario_json, "<scenario>");
        const ControllerParams c =
            controller_for_case(parse_controller_json(controller_json, "<controller>"), resolve_scenario_case(s, label));
        nb::dict d;
        d["ekf_process_model_includes"] = c.ekf.process_model_includes;
        d["gimbal_backlash_inverse"] = c.compensation.gimbal_backlash_inverse;
        return d;
      },
      "controller_json"_a, "scenario_json"_a, "label"_a,
      "The controller file's parts a scenario case changes, as the case flies them: "
      "ekf_process_model_includes, gimbal_backlash_inverse");
  m.def(
      "simulate_closed_loop",
      [](const std::string& vehicle_json, const std::string& controller_json, const std::string& scenario_json,
         const std::string& plant, const std::string& controller, const std::string& estimator,
         const std::string& nmpc_method, double compute_delay_s, bool measured_delay, bool draw_cg_offset,
         const std::vector<std::uint64_t>& seeds, int threads, bool keep_trajectories, const nb::dict& plant_options,
         const nb::object& stop, const std::string& scenario_case) {
        const VehicleParams v = parse_vehicle_json(vehicle_json, "<vehicle>");
        ControllerParams c = parse_controller_json(controller_json, "<controller>");
        const ScenarioParams s = parse_scenario_json(scenario_json, "<scenario>");
        ClosedLoopConfig cfg = closed_loop_config(v, c, s, plant, controller, estimator, nmpc_method, compute_delay_s,
                                                  measured_delay, draw_cg_offset, plant_options, scenario_case);
        if (!stop.is_none()) {
          // a Python callable asked under the GIL; one that raises means stop too
          cfg.stop = [stop]() {
            nb::gil_scoped_acquire gil;
            try {
              return nb::cast<bool>(stop());
            } catch (...) {
              return true;
            }
          };
        }
        std::vector<ClosedLoopResult> runs;
        {
          nb::gil_scoped_release release;
          runs = run_closed_loop_batch(v, c, s, cfg, seeds, threads, keep_trajectories);
        }
        nb::list out;
        for (size_t i = 0; i < runs.size(); ++i) {
          nb::dict d = closed_loop_result_dict(runs[i], seeds[i], cfg.keep_sensors);
          out.append(d);
        }
        return out;
      },
      "vehicle_json"_a, "controller_json"_a, "scenario_json"_a, "plant"_a = "", "controller"_a = "",
      "estimator"_a = "ekf", "nmpc_method"_a = "", "compute_delay_s"_a = 0.01, "measured_delay"_a = false,
      "draw_cg_offset"_a = true, "seeds"_a = std::vector<std::uint64_t>{0}, "threads"_a = 0,
      "keep_trajectories"_a = true, "plant_options"_a = nb::dict(), "stop"_a = nb::none(), "scenario_case"_a = "",
      "Closed-loop flights (one per seed) of the scenario; results in seed order. `scenario_case`: the label "
      "whose case (vtvl/scenario_case.hpp) sets the plant, the controller kind, the controller file's EKF model and "
      "backlash inverse and the NMPC's prediction backlash; `plant` and `controller` ('' = the case's, or nmpc) "
      "override it. `stop`: a callable asked once per controller step; when it returns true the flights end with "
      "RuntimeError('... stopped by the caller ...')");
}

}  // namespace vtvl_py
