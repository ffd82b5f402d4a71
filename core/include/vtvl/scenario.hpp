// The scenario file (format of jobs/paper/scenario.json, schema
// vtvl.scenario/1): reference trajectory, initial state, simulation settings,
// MIL-F-8785C wind, disturbances, stability thresholds.
#pragma once
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "vtvl/types.hpp"

namespace vtvl {

struct Waypoint {
  double t_s = 0;                       // time [s]
  Vec3 position_ned_m = Vec3::Zero();   // reference position, NED from start [m]
};

// Position reference of Table 3: linear between waypoints, held after the last.
struct Reference {
  std::vector<Waypoint> waypoints;      // strictly increasing in time
  Vec3 position(double t_s) const;      // p_r(t) [m]
  Vec3 velocity(double t_s) const;      // d p_r / dt (piecewise constant) [m/s]
};

struct InitialState {
  Vec3 position_ned_m = Vec3::Zero();       // [m]
  Vec3 velocity_ned_m_s = Vec3::Zero();     // [m/s]
  Vec4 quaternion_body_to_ned{1, 0, 0, 0};  // scalar first, normalised on load [-]
  Vec3 omega_body_rad_s = Vec3::Zero();     // [rad/s]
  Vec3 gimbal_rad = Vec3::Zero();           // [rad]
  bool throttle_hover_trim = true;          // "hover trim" (else throttle_state below)
  double throttle_state = 0;                // xi when not hover trim [-]
};

struct SimulationSettings {
  double relative_tolerance = 1e-4;   // Dormand-Prince rtol [-]
  double absolute_tolerance = 1e-7;   // Dormand-Prince atol
  double controller_rate_hz = 10;     // controller / ZOH rate [Hz]
};

// MIL-F-8785C wind shear: u = W_ref ln(h/z0) / ln(h_ref/z0), zero below z0.
struct WindShear {
  double reference_speed_m_s = 1.0;   // W_ref [m/s]
  double reference_height_m = 6.0;    // h_ref [m]
  double z0_ft = 0.15;                // roughness length [ft]
  double from_direction_deg = 270.0;  // direction the wind blows from, clockwise from north [deg]
};

// MIL-F-8785C Dryden turbulence, low-altitude form, frozen and convected.
struct DrydenParams {
  bool enabled = true;                // false: no turbulence
  double w20_m_s = 5.0;               // wind speed at 20 ft [m/s]
  double reference_height_m = 6.0;    // [m]
  double wingspan_m = 1.0;            // b, for the rotary components [m]
  double min_height_ft = 10.0;        // floor of h in the scale formulas [ft]
  double convection_speed_m_s = 5.0;  // Taylor's frozen-turbulence speed [m/s]
};

// Discrete 1-cosine gust per NED axis.
struct GustParams {
  bool enabled = true;                      // false: no gust
  double start_s = 20.0;                    // onset time [s]
  Vec3 length_m{120, 120, 80};              // gust lengths d_m per axis [m]
  Vec3 amplitude_m_s{3.6, 3.0, 3.0};        // amplitudes V_m per axis [m/s]
  double convection_speed_m_s = 5.0;        // x = speed * (t - start) [m/s]
};

struct WindParams {
  bool enabled = true;  // false: calm air
  WindShear shear;
  DrydenParams dryden;
  GustParams gust;
};

struct Disturbances {
  Vec3 gimbal_backlash_half_width_rad{deg2rad(1), deg2rad(2), deg2rad(2)};  // [rad]
  Vec3 cg_offset_bounds_m{0.1, 0.02, 0.02};  // Monte Carlo CG offset bounds [m]
  double landing_pad_height_bound_m = 0.05;  // landing surface height drawn within +-this of nominal [m]
};

// The test flight: its landing mode, the limits of its flight plan, the landing site.
struct LandingParams {
  std::string mode = "flight_test";         // "flight_test" | "paper_compat" (docs/paper-notes.md, Landing)
  double terminal_descent_speed_m_s = 0.3;  // touchdown speed of the terminal descent [m/s]
  double max_speed_m_s = 1.0;               // flight plan speed limit (reference.flight_test) [m/s]
  double max_acceleration_m_s2 = 0.5;       // flight plan acceleration limit [m/s^2]
  double pad_height_m = 0;                  // nominal landing surface height above the take-off pad [m]
};

struct StabilityThresholds {
  double max_tilt_rad = deg2rad(30);          // [rad]
  double max_body_rate_rad_s = deg2rad(90);   // [rad/s]
  double max_position_error_m = 5.0;          // [m]
  double touchdown_max_vertical_speed_m_s = 1.0;  // [m/s]
};

struct ScenarioCase {
  std::string plant;        // "ideal" | "mismatch"
  std::string weights;      // "initial" (the controller file given) | "optimized" (controller_file)
  std::string description;  // free text
  std::string controller = "nmpc";  // "nmpc" | "pid" (the verification baseline)
  std::string controller_file;      // tuned controller file, relative to the scenario file ("" = none)
  std::vector<std::string> nmpc_prediction_includes;  // effects the NMPC model includes ("gimbal_backlash": II-naive)
  // Replaces the controller file's ekf.process_model_includes for this case
  // (the ideal-model scenarios: the controller models no backlash or
  // compliance); without "gimbal_backlash" the backlash inverse is off too.
  std::optional<std::vector<std::string>> ekf_process_model_includes;
};

struct ScenarioParams {
  std::string name;
  double duration_s = 60;
  Reference reference;
  InitialState initial_state;
  SimulationSettings simulation;
  WindParams wind;
  Disturbances disturbances;
  LandingParams landing;
  StabilityThresholds stability;
  std::map<std::string, ScenarioCase> cases;  // "I", "II", ...
};

ScenarioParams load_scenario_file(const std::string& path);
ScenarioParams parse_scenario_json(const std::string& json_text, const std::string& file_label = "<scenario>");

}  // namespace vtvl
