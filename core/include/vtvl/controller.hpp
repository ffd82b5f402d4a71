// The controller file (format of jobs/paper/controller.json, schema
// vtvl.controller/1): NMPC tuning of Table 1, EKF settings, PID+FF gains.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "vtvl/types.hpp"

namespace vtvl {

struct NmpcWeights {
  Vec3 omega{1, 1, 1};            // output weight on body rates
  Vec3 position{3, 3, 2};         // output weight on NED position
  Vec3 velocity{2, 2, 2};         // output weight on NED velocity
  Vec3 input_gimbal{0.1, 1, 1};   // input weight on gimbal commands
  double input_throttle = 1;      // input weight on throttle (deviation from hover trim)
  Vec3 rate_gimbal{5, 1, 1};      // input-increment weight on gimbal commands
  double rate_throttle = 1;       // input-increment weight on throttle
  double slack = 50;              // weight on eps^2
};

struct NmpcConfig {
  double sample_time_s = 0.1;                 // [s]
  int prediction_horizon = 8;                 // N
  std::vector<int> control_horizon_blocks{4, 2};  // move blocking
  NmpcWeights weights;
  Vec3 omega_abs_max_rad_s{deg2rad(2), deg2rad(15), deg2rad(15)};  // soft [rad/s]
  double position_down_max_m = 0.0;                                // soft p_down <= this [m]
  Vec2 velocity_horizontal_abs_max_m_s{2, 2};                      // soft |v_n|, |v_e| [m/s]
  Vec3 gimbal_abs_max_rad{deg2rad(3), deg2rad(15), deg2rad(15)};   // hard [rad]
  double throttle_min = 0.5;                  // hard, fraction of max [-]
  double throttle_max = 1.0;                  // hard, fraction of max [-]
  Vec3 gimbal_rate_abs_max_rad_s{deg2rad(30), deg2rad(100), deg2rad(100)};  // hard [rad/s]
  double prediction_gravity_m_s2 = kStandardGravity;  // [m/s^2]
  int rk4_substeps = 4;                       // per sample
  std::string solver_method = "sqp";          // "sqp" | "rti"
  std::string qp_formulation = "condensed";   // "condensed" | "sparse" (optional key solver.qp_formulation)
  int max_sqp_iterations = 10;
  double tolerance = 1e-6;                    // KKT residual
  bool warm_start = true;
};

struct EkfConfig {
  double rate_hz = 10;                          // update rate [Hz]
  std::vector<std::string> process_model_includes;  // effects the EKF models
};

struct PidGains {
  Vec3 attitude_kp = Vec3::Zero();     // [1/s^2] per axis on quaternion error
  Vec3 attitude_ki = Vec3::Zero();
  Vec3 attitude_kd = Vec3::Zero();
  Vec3 position_kp = Vec3::Zero();     // [1/s^2]
  Vec3 position_ki = Vec3::Zero();
  Vec3 position_kd = Vec3::Zero();
};

// Actuator compensation in the command path (controller file, optional
// "actuator_compensation"): a backlash inverse on the gimbal commands. The
// NMPC (or PID) then commands the gimbal side of the play; the motor command
// is u + hw sign(u - p), p the play position replicated by the ideal play
// operator, hw the play the EKF models (the vehicle file's, effects
// overriding). A desired move within dead_zone of p holds the motor (no
// chatter on noise). Needs "gimbal_backlash" in ekf.process_model_includes.
struct ActuatorCompensation {
  bool gimbal_backlash_inverse = false;
  double dead_zone_rad = 0.05 * kPi / 180;  // [rad]
};

// The controller file's "mission" block: the flight software's thresholds.
struct MissionParams {
  double liftoff_altimeter_m = 0.05;          // lift-off: altimeter above this [m]
  double takeoff_hover_height_m = 1.0;        // the plan climbs vertically to this height first [m] (0: none)
  double takeoff_hover_s = 3.0;               // and hovers there this long before the first waypoint [s]
  double terminal_descent_height_m = 0.6;     // the descent profile's blend height above the target [m]
  double max_depth_below_target_m = 0.3;      // the descent continues this far below the target; the NMPC's soft floor [m]
  int touchdown_leg_switches_min = 1;         // closed switches that mean contact [-]
  double touchdown_altimeter_max_m = 0.08;    // altimeter at or below this means contact [m]
  double touchdown_debounce_s = 0.03;         // conditions held this long [s]
  double touchdown_stall_speed_m_s = 0.1;     // second cue: the estimated descent rate below this ... [m/s]
  double touchdown_stall_s = 0.1;             // ... with the altimeter at contact, held this long [s]
  double takeoff_observer_moment_gain = 0.65; // the disturbance observer's moment gain during the take-off [-]
  double takeoff_observer_s = 3.0;            // from the start this long (then the flight gain) [s]
  double idle_time_s = 1.0;                   // from touchdown to the engine cut [s]
  double throttle_ramp_s = 0.0;               // the throttle ramps from its touchdown value to idle over this [s]
  double abort_tilt_rad = deg2rad(25);        // abort above this estimated tilt [rad]
  double abort_body_rate_rad_s = deg2rad(60); // abort above this estimated body rate [rad/s]
  double abort_position_error_m = 2.0;        // abort beyond this estimated error from the plan [m]
  std::string abort_action = "land_here";     // "land_here" | "hold" | "cut"
  double abort_cut_below_height_m = 0.3;      // "cut": cut at once below this altimeter reading [m]
};

struct ControllerParams {
  std::string name;
  NmpcConfig nmpc;
  EkfConfig ekf;
  ActuatorCompensation compensation;
  std::optional<PidGains> pid_gains;  // null in the paper's file
  MissionParams mission;              // the flight software's thresholds (vtvl/mission.hpp)
};

ControllerParams load_controller_file(const std::string& path);
ControllerParams parse_controller_json(const std::string& json_text, const std::string& file_label = "<controller>");

}  // namespace vtvl
