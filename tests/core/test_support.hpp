// Shared helpers of the C++ tests: the shipped files and edited copies.
#pragma once
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "vtvl/scenario.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl_test {

inline std::string paper_file(const std::string& name) { return std::string(VTVL_SOURCE_DIR) + "/jobs/paper/" + name; }

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return nlohmann::json::parse(s.str());
}

// The shipped vehicle with an edit applied to its JSON document.
inline vtvl::VehicleParams edited_vehicle(const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json j = read_json(paper_file("vehicle.json"));
  edit(j);
  return vtvl::parse_vehicle_json(j.dump(), "edited-vehicle.json");
}

inline vtvl::VehicleParams paper_vehicle() { return vtvl::load_vehicle_file(paper_file("vehicle.json")); }

// The paper's scenario in calm air (no shear, turbulence or gust).
inline vtvl::ScenarioParams calm_scenario() {
  vtvl::ScenarioParams s = vtvl::load_scenario_file(paper_file("scenario.json"));
  s.wind.enabled = false;
  return s;
}

}  // namespace vtvl_test
