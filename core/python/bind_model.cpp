// Bindings of the vehicle model: vehicle/controller/scenario files, mass
// properties, f and its Jacobians, hover trim, open-loop simulation.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include "bindings.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/model.hpp"
#include "vtvl/open_loop.hpp"
#include "vtvl/scenario.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace vtvl_py {

using namespace vtvl;

namespace {

struct PyVehicle {
  VehicleParams params;
  VehicleModel model;
  PyVehicle(const std::string& json_text, const std::string& label, double gravity, bool drag)
      : params(parse_vehicle_json(json_text, label)), model(params, gravity, drag) {}
};

nb::dict mass_dict(const MassProperties& mp) {
  nb::dict d;
  d["mass_kg"] = mp.mass_kg;
  d["cg_body_m"] = Vec3(mp.cg_body_m);
  d["inertia_kgm2"] = Mat3(mp.inertia_kgm2);
  return d;
}

State as_state(const VecX& x) {
  if (x.size() != kNx) throw nb::value_error("x must have 21 elements");
  return x;
}
Input as_input(const VecX& u) {
  if (u.size() != kNu) throw nb::value_error("u must have 4 elements");
  return u;
}
Environment make_env(const Vec3& wind, double rho) {
  Environment e;
  e.wind_ned_m_s = wind;
  e.air_density_kg_m3 = rho;
  return e;
}

}  // namespace

void bind_model(nb::module_& m) {
  m.attr("nx") = kNx;
  m.attr("nu") = kNu;
  m.attr("ny") = kNy;

  nb::class_<PyVehicle>(m, "Vehicle", "A validated vehicle file and its flat-Earth model (paper section 2)")
      .def(nb::init<const std::string&, const std::string&, double, bool>(), "json_text"_a, "label"_a = "<vehicle>",
           "gravity_m_s2"_a = kStandardGravity, "drag"_a = true)
      .def_prop_ro("name", [](const PyVehicle& v) { return v.params.name; })
      .def_prop_ro("engine_count", [](const PyVehicle& v) { return v.params.engine_count; })
      .def_prop_ro("fuel_initial_kg", [](const PyVehicle& v) { return v.params.fuel_initial_kg; })
      .def_prop_ro("fuel_reserve_kg", [](const PyVehicle& v) { return v.params.fuel_reserve_kg; })
      .def_prop_ro("thrust_max_each_N", [](const PyVehicle& v) { return v.params.thrust_max_each_N; })
      .def_prop_ro("gravity_m_s2", [](const PyVehicle& v) { return v.model.constants().gravity_m_s2; })
      .def_prop_ro("command_limits_rad", [](const PyVehicle& v) { return Vec3(v.params.command_limits_rad); })
      .def("servo", [](const PyVehicle& v, int axis) {
        if (axis < 0 || axis > 2) throw nb::index_error("axis must be 0, 1 or 2");
        return std::make_tuple(v.params.servo[axis].natural_freq_hz, v.params.servo[axis].damping_ratio);
      })
      .def("throttle_constants", [](const PyVehicle& v) { return std::make_tuple(v.params.throttle_kc, v.params.throttle_ke); })
      .def("mass_properties", [](const PyVehicle& v, double fuel_kg) { return mass_dict(v.model.mass_properties(fuel_kg)); },
           "fuel_kg"_a, "Mass, CG and inertia about the CG with fuel_kg on board")
      .def("dry_mass_properties", [](const PyVehicle& v) { return mass_dict(dry_mass_properties(v.params)); })
      .def("tank_fuel_kg", [](const PyVehicle& v, double fuel_kg) { return tank_fuel_kg(v.params, fuel_kg); })
      .def("engine_mounts", [](const PyVehicle& v) {
        std::vector<std::tuple<Vec3, Vec3>> out;
        for (const auto& e : engine_mounts(v.params)) out.emplace_back(e.position_body_m, e.install_euler_rad);
        return out;
      })
      .def("gimbal_frame_inertia", [](const PyVehicle& v) { return gimbal_frame_inertia(v.params); })
      .def("f", [](const PyVehicle& v, const VecX& x, const VecX& u, double fuel_kg, const Vec3& wind, double rho) {
             State dx;
             v.model.derivative(as_state(x), as_input(u), v.model.mass_properties(fuel_kg), make_env(wind, rho), dx);
             return VecX(dx);
           }, "x"_a, "u"_a, "fuel_kg"_a, "wind_ned_m_s"_a = Vec3::Zero(), "air_density_kg_m3"_a = 1.225,
           "State derivative f(x, u) (21) at the mass properties of fuel_kg")
      .def("jacobians", [](const PyVehicle& v, const VecX& x, const VecX& u, double fuel_kg, const Vec3& wind, double rho) {
             State dx;
             StateMatrix A;
             InputMatrix B;
             v.model.jacobians(as_state(x), as_input(u), v.model.mass_properties(fuel_kg), make_env(wind, rho), dx, A, B);
             return std::make_tuple(VecX(dx), MatX(A), MatX(B));
           }, "x"_a, "u"_a, "fuel_kg"_a, "wind_ned_m_s"_a = Vec3::Zero(), "air_density_kg_m3"_a = 1.225,
           "(f, df/dx, df/du) by forward-mode automatic differentiation")
      .def("f_with_fuel", [](const PyVehicle& v, const VecX& x, const VecX& u, const Vec3& wind, double rho) {
             if (x.size() != kNxFuel) throw nb::value_error("x must have 22 elements (21 states + fuel)");
             VecX dx(kNxFuel);
             open_loop_derivative(v.model, x, as_input(u), make_env(wind, rho), dx);
             return dx;
           }, "x"_a, "u"_a, "wind_ned_m_s"_a = Vec3::Zero(), "air_density_kg_m3"_a = 1.225,
           "Derivative of the 22-state (model + fuel mass) used by the open-loop simulation")
      .def("wrench", [](const PyVehicle& v, const VecX& x, double fuel_kg, const Vec3& wind, double rho) {
             const Wrench w = v.model.wrench(as_state(x), v.model.mass_properties(fuel_kg), make_env(wind, rho));
             return std::make_tuple(Vec3(w.force_body_N), Vec3(w.moment_body_Nm));
           }, "x"_a, "fuel_kg"_a, "wind_ned_m_s"_a = Vec3::Zero(), "air_density_kg_m3"_a = 1.225,
           "Force and moment about the CG in body axes")
      .def("fuel_flow_kg_s", [](const PyVehicle& v, const VecX& x) { return v.model.fuel_flow_kg_s(as_state(x)); })
      .def("effective_throttle", [](const PyVehicle& v, double xi) { return v.model.effective_throttle(xi); })
      .def("hover_trim", [](const PyVehicle& v, double mass_kg) {
        const HoverTrim h = v.model.hover_trim(mass_kg);
        nb::dict d;
        d["throttle_ratio"] = h.throttle_ratio;
        d["throttle_state"] = h.throttle_state;
        d["thrust_total_N"] = h.thrust_total_N;
        d["feasible"] = h.feasible;
        return d;
      }, "mass_kg"_a)
      .def("hover_state", [](const PyVehicle& v, double mass_kg) { return VecX(v.model.hover_state(mass_kg)); }, "mass_kg"_a)
      .def("simulate",
           [](const PyVehicle& v, const VecX& x0, const std::vector<double>& t_cmd, const RowMatX& u_cmd, double t_end,
              const std::string& method, double rtol, double atol, double rk4_step_s, double output_dt_s,
              const Vec3& wind, double rho, bool renormalize) {
             if (u_cmd.cols() != kNu || u_cmd.rows() != static_cast<long>(t_cmd.size()))
               throw nb::value_error("u_cmd must be (len(t_cmd), 4)");
             std::vector<Input> u(t_cmd.size());
             for (size_t k = 0; k < t_cmd.size(); ++k) u[k] = u_cmd.row(static_cast<long>(k)).transpose();
             OpenLoopSettings s;
             s.method = method;
             s.rtol = rtol;
             s.atol = atol;
             s.rk4_step_s = rk4_step_s;
             s.output_dt_s = output_dt_s;
             s.environment = make_env(wind, rho);
             s.renormalize_quaternion = renormalize;
             OpenLoopResult r;
             {
               nb::gil_scoped_release release;
               r = simulate_open_loop(v.model, x0, t_cmd, u, t_end, s);
             }
             RowMatX X(static_cast<long>(r.states.size()), kNxFuel);
             for (size_t i = 0; i < r.states.size(); ++i) X.row(static_cast<long>(i)) = r.states[i].transpose();
             nb::dict d;
             d["time_s"] = Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(r.time_s.data(), static_cast<long>(r.time_s.size())));
             d["states"] = X;
             d["status"] = std::string(to_string(r.status));
             d["steps_accepted"] = r.stats.steps_accepted;
             d["steps_rejected"] = r.stats.steps_rejected;
             d["rhs_evaluations"] = r.stats.rhs_evaluations;
             return d;
           },
           "x0"_a, "t_cmd"_a, "u_cmd"_a, "t_end"_a, "method"_a = "dp54", "rtol"_a = 1e-4, "atol"_a = 1e-7,
           "rk4_step_s"_a = 1e-3, "output_dt_s"_a = 0.01, "wind_ned_m_s"_a = Vec3::Zero(),
           "air_density_kg_m3"_a = 1.225, "renormalize_quaternion"_a = true,
           "Open-loop flight under zero-order-held commands; states are 22-vectors (model + fuel)");

  m.def("validate_controller", [](const std::string& text, const std::string& label) {
    const ControllerParams c = parse_controller_json(text, label);
    return c.name;
  }, "json_text"_a, "label"_a = "<controller>", "Validates a controller file; returns its name");
  m.def("validate_scenario", [](const std::string& text, const std::string& label) {
    const ScenarioParams s = parse_scenario_json(text, label);
    return s.name;
  }, "json_text"_a, "label"_a = "<scenario>", "Validates a scenario file; returns its name");
  m.def("reference_position", [](const std::string& text, const std::vector<double>& t) {
    const ScenarioParams s = parse_scenario_json(text, "<scenario>");
    RowMatX P(static_cast<long>(t.size()), 3);
    for (size_t i = 0; i < t.size(); ++i) P.row(static_cast<long>(i)) = s.reference.position(t[i]).transpose();
    return P;
  }, "scenario_json"_a, "t_s"_a, "The scenario's position reference p_r(t) (Table 3), NED [m]");
}

}  // namespace vtvl_py
