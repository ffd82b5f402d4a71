// Bindings of the NMPC (paper section 3): vtvl._core.Nmpc over JSON texts.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>

#include <memory>

#include "bindings.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/mass_properties.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/scenario.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace vtvl_py {

using namespace vtvl;

namespace {

struct PyNmpc {
  VehicleParams vehicle;
  NmpcSettings settings;
  Nmpc nmpc;
  double default_mass_kg = 0;

  PyNmpc(const std::string& vehicle_json, const std::string& vehicle_label, const std::string& controller_json,
         const std::string& controller_label, const std::string& scenario_json, const std::string& scenario_label,
         const nb::dict& overrides) {
    vehicle = parse_vehicle_json(vehicle_json, vehicle_label);
    settings = nmpc_settings(parse_controller_json(controller_json, controller_label).nmpc);
    for (auto [key, value] : overrides) {
      const std::string k = nb::cast<std::string>(key);
      if (k == "method") {
        const std::string m = nb::cast<std::string>(value);
        if (m == "sqp") settings.method = NmpcMethod::sqp;
        else if (m == "rti") settings.method = NmpcMethod::rti;
        else throw InputError("<nmpc settings>", "method", "must be \"sqp\" or \"rti\"");
      } else if (k == "qp_formulation") {
        const std::string f = nb::cast<std::string>(value);
        if (f == "condensed") settings.qp_formulation = NmpcQpFormulation::condensed;
        else if (f == "sparse") settings.qp_formulation = NmpcQpFormulation::sparse;
        else throw InputError("<nmpc settings>", "qp_formulation", "must be \"condensed\" or \"sparse\"");
      } else if (k == "max_sqp_iterations") {
        settings.max_sqp_iterations = nb::cast<int>(value);
      } else if (k == "tolerance") {
        settings.tolerance = nb::cast<double>(value);
      } else if (k == "max_solve_time_s") {
        settings.max_solve_time_s = nb::cast<double>(value);
      } else if (k == "rk4_substeps") {
        settings.rk4_substeps = nb::cast<int>(value);
      } else if (k == "warm_start") {
        settings.warm_start = nb::cast<bool>(value);
      } else if (k == "velocity_reference") {
        const std::string m = nb::cast<std::string>(value);
        if (m == "reference") settings.velocity_reference = NmpcVelocityReference::reference;
        else if (m == "zero") settings.velocity_reference = NmpcVelocityReference::zero;
        else throw InputError("<nmpc settings>", "velocity_reference", "must be \"reference\" or \"zero\"");
      } else if (k == "qp_warm_start_shift") {
        settings.qp_warm_start_shift = nb::cast<double>(value);
      } else if (k == "qp_eps_abs") {
        settings.qp.eps_abs = nb::cast<double>(value);
      } else {
        throw InputError("<nmpc settings>", k, "unknown setting");
      }
    }
    if (!scenario_json.empty()) {
      const ScenarioParams sc = parse_scenario_json(scenario_json, scenario_label);
      nmpc.setup(vehicle, settings, &sc.reference);
    } else {
      nmpc.setup(vehicle, settings, nullptr);
    }
    default_mass_kg = mass_properties(vehicle, vehicle.fuel_initial_kg).mass_kg;
  }
};

State as_state(const VecX& x) {
  if (x.size() != kNx) throw nb::value_error("x0 must have 21 elements");
  return x;
}
Input as_input(const VecX& u) {
  if (u.size() != kNu) throw nb::value_error("u_prev must have 4 elements");
  return u;
}

nb::dict report(const Nmpc& n) {
  const NmpcInfo& i = n.info();
  nb::dict d;
  d["status"] = std::string(to_string(i.status));
  d["optimized"] = is_optimized(i.status);
  d["command_source"] = std::string(to_string(i.command_source));
  d["last_qp_status"] = std::string(to_string(i.last_qp_status));
  d["sqp_iterations"] = i.sqp_iterations;
  d["qp_iterations"] = i.qp_iterations;
  d["qp_warm_fallbacks"] = i.qp_warm_fallbacks;
  d["kkt_residual"] = i.kkt_residual;
  d["stationarity"] = i.stationarity;
  d["constraint_violation"] = i.constraint_violation;
  d["cost"] = i.cost;
  d["slack"] = i.slack;
  d["step_length"] = i.step_length;
  d["solve_time_s"] = i.solve_time_s;
  d["preparation_time_s"] = i.preparation_time_s;
  d["feedback_time_s"] = i.feedback_time_s;
  const NmpcSolution& s = n.solution();
  d["x_plan"] = RowMatX(s.x.transpose());
  d["u_plan"] = RowMatX(s.u.transpose());
  d["y_plan"] = RowMatX(s.y.transpose());
  d["reference"] = RowMatX(s.reference.transpose());
  return d;
}

}  // namespace

void bind_nmpc(nb::module_& m) {
  nb::class_<PyNmpc>(m, "Nmpc", "The SQP NMPC of paper section 3 (Table 1) over vehicle/controller/scenario JSON")
      .def(nb::init<const std::string&, const std::string&, const std::string&, const std::string&, const std::string&,
                    const std::string&, const nb::dict&>(),
           "vehicle_json"_a, "vehicle_label"_a, "controller_json"_a, "controller_label"_a, "scenario_json"_a = "",
           "scenario_label"_a = "<scenario>", "overrides"_a = nb::dict())
      .def_prop_ro("horizon", [](const PyNmpc& p) { return p.nmpc.dims().horizon; })
      .def_prop_ro("sample_time_s", [](const PyNmpc& p) { return p.settings.sample_time_s; })
      .def_prop_ro("default_mass_kg", [](const PyNmpc& p) { return p.default_mass_kg; })
      .def_prop_ro("num_variables", [](const PyNmpc& p) { return p.nmpc.dims().num_variables; })
      .def_prop_ro("num_constraints", [](const PyNmpc& p) { return p.nmpc.dims().num_constraints; })
      .def("step",
           [](PyNmpc& p, double t, const VecX& x0, const VecX& u_prev, double mass) {
             const State x = as_state(x0);
             const Input up = as_input(u_prev);
             Input u;
             {
               nb::gil_scoped_release release;
               p.nmpc.step(t, x, up, mass, u);
             }
             return std::make_tuple(VecX(u), report(p.nmpc));
           },
           "t_s"_a, "x0"_a, "u_prev"_a, "mass_kg"_a, "One step with the scenario's reference preview: (u, report)")
      .def("step_with_reference",
           [](PyNmpc& p, const VecX& x0, const VecX& u_prev, double mass, const RowMatX& reference) {
             const int N = p.nmpc.dims().horizon;
             if (reference.rows() != N || reference.cols() != kNy)
               throw nb::value_error(("reference must be (" + std::to_string(N) + ", 9)").c_str());
             const State x = as_state(x0);
             const Input up = as_input(u_prev);
             const MatX R = reference.transpose();
             Input u;
             {
               nb::gil_scoped_release release;
               p.nmpc.step_with_reference(x, up, mass, R, u);
             }
             return std::make_tuple(VecX(u), report(p.nmpc));
           },
           "x0"_a, "u_prev"_a, "mass_kg"_a, "reference"_a,
           "One step with explicit output references r_1..r_N, shape (N, 9): (u, report)")
      .def("prepare", [](PyNmpc& p, double t, double mass) { p.nmpc.prepare(t, mass); }, "t_s"_a, "mass_kg"_a,
           "RTI preparation for the step at t_s")
      .def("reset", [](PyNmpc& p) { p.nmpc.reset(); }, "Forget the warm start");
}

}  // namespace vtvl_py
