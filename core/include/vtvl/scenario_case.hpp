// What a scenario label means for a flight (the scenario file's "scenarios"
// cases): which plant configuration flies, which controller, from which
// controller file, which effects the EKF's process model and the NMPC's
// prediction model include, and whether the backlash inverse is on. The
// closed loop and the Python front end both take the case from here.
//
// The rules: a case's ekf_process_model_includes replaces the controller
// file's (the ideal-model cases model no backlash or compliance); without
// "gimbal_backlash" there the backlash inverse is off too, since it inverts
// the play the EKF models. A case whose nmpc_prediction_includes has
// "gimbal_backlash" (II-naive) flies without the backlash inverse: the NMPC's
// prediction carries the play, so the inverse would compensate it twice
// (run_closed_loop enforces this whatever the caller passes).
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "vtvl/controller.hpp"
#include "vtvl/scenario.hpp"

namespace vtvl {

struct ClosedLoopConfig;
struct VehicleParams;

struct ScenarioCaseEffects {
  std::string label;                 // the scenario label ("II", ...)
  std::string plant;                 // plant configuration name for make_plant_config ("ideal" | "mismatch")
  std::string controller = "nmpc";   // "nmpc" | "pid"
  std::string weights;               // "initial" | "optimized"
  std::string controller_file;       // tuned controller file relative to the scenario file ("": the one given)
  bool nmpc_prediction_backlash = false;  // the play in the NMPC's prediction model (II-naive)
  std::optional<std::vector<std::string>> ekf_process_model_includes;  // replaces the controller file's
  bool backlash_inverse_allowed = true;   // false: the case flies without the backlash inverse
};

// The case of `label`; InputError naming scenarios and the labels there are when there is none.
ScenarioCaseEffects resolve_scenario_case(const ScenarioParams& scenario, const std::string& label,
                                          const std::string& file_label = "<scenario>");
// The effects of a case (its label left empty).
ScenarioCaseEffects scenario_case_effects(const ScenarioCase& c);

// The controller as the case flies it: EKF process model replaced, backlash inverse off where the case says.
ControllerParams controller_for_case(const ControllerParams& controller, const ScenarioCaseEffects& effects);

// The closed-loop configuration's case-dependent parts: the controller kind, the plant configuration by
// name (the vehicle file's effects on top) and the NMPC's prediction backlash.
void configure_for_case(ClosedLoopConfig& config, const VehicleParams& vehicle, const ScenarioCaseEffects& effects);

// The controller the closed loop flies under `config`: with the NMPC's prediction backlash the backlash
// inverse is off (it would compensate the play twice).
ControllerParams controller_for_config(const ControllerParams& controller, const ClosedLoopConfig& config);

}  // namespace vtvl
