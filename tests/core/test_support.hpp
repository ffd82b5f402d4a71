// Shared helpers of the C++ tests: the shipped files and edited copies.
#pragma once
#include <cmath>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>

#include "vtvl/model.hpp"
#include "vtvl/quaternion.hpp"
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

// A random state near hover: attitude within a few degrees, small rates,
// offsets in position and velocity, gimbal and throttle near trim.
inline vtvl::State random_near_hover(const vtvl::VehicleModel& model, double mass, std::mt19937& gen) {
  using namespace vtvl;
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  State x = model.hover_state(mass);
  const Vec3 rv(deg2rad(3) * U(gen), deg2rad(3) * U(gen), deg2rad(3) * U(gen));
  const double a = rv.norm();
  Vec4 dq(std::cos(a / 2), 0, 0, 0);
  if (a > 0) dq.tail<3>() = std::sin(a / 2) * rv / a;
  x.segment<4>(ix::q) = quat_multiply<double>(x.segment<4>(ix::q), dq);
  for (int i = 0; i < 3; ++i) {
    x(ix::omega + i) = deg2rad(1) * U(gen);
    x(ix::pos + i) = 0.3 * U(gen);
    x(ix::vel + i) = 0.2 * U(gen);
    x(ix::gimbal + i) = deg2rad(0.5) * U(gen);
  }
  x(ix::throttle) += 0.01 * U(gen);
  return x;
}

}  // namespace vtvl_test
