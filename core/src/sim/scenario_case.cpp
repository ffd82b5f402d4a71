// Scenario-case resolution: see vtvl/scenario_case.hpp.
#include "vtvl/scenario_case.hpp"

#include <algorithm>

#include "vtvl/closed_loop.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/plant.hpp"

namespace vtvl {

namespace {
bool has(const std::vector<std::string>& v, const char* s) { return std::find(v.begin(), v.end(), s) != v.end(); }
}  // namespace

ScenarioCaseEffects scenario_case_effects(const ScenarioCase& c) {
  ScenarioCaseEffects e;
  e.plant = c.plant;
  e.controller = c.controller;
  e.weights = c.weights;
  e.controller_file = c.weights == "initial" ? std::string() : c.controller_file;
  e.nmpc_prediction_backlash = has(c.nmpc_prediction_includes, "gimbal_backlash");
  e.ekf_process_model_includes = c.ekf_process_model_includes;
  e.backlash_inverse_allowed = !e.nmpc_prediction_backlash &&
                               (!c.ekf_process_model_includes || has(*c.ekf_process_model_includes, "gimbal_backlash"));
  return e;
}

ScenarioCaseEffects resolve_scenario_case(const ScenarioParams& scenario, const std::string& label,
                                          const std::string& file_label) {
  const auto it = scenario.cases.find(label);
  if (it == scenario.cases.end()) {
    std::string have;
    for (const auto& c : scenario.cases) have += (have.empty() ? "" : ", ") + c.first;
    throw InputError(file_label, "scenarios", "no scenario named '" + label + "' (have " + have + ")");
  }
  ScenarioCaseEffects e = scenario_case_effects(it->second);
  e.label = label;
  return e;
}

ControllerParams controller_for_case(const ControllerParams& controller, const ScenarioCaseEffects& effects) {
  ControllerParams c = controller;
  if (effects.ekf_process_model_includes) c.ekf.process_model_includes = *effects.ekf_process_model_includes;
  if (!effects.backlash_inverse_allowed) c.compensation.gimbal_backlash_inverse = false;
  return c;
}

void configure_for_case(ClosedLoopConfig& config, const VehicleParams& vehicle, const ScenarioCaseEffects& effects) {
  config.controller = effects.controller;
  config.plant = make_plant_config(vehicle, effects.plant);
  config.nmpc_prediction_backlash = effects.nmpc_prediction_backlash;
}

ControllerParams controller_for_config(const ControllerParams& controller, const ClosedLoopConfig& config) {
  ControllerParams c = controller;
  if (config.nmpc_prediction_backlash) c.compensation.gimbal_backlash_inverse = false;
  return c;
}

}  // namespace vtvl
