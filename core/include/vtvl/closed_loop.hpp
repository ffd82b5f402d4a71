// The closed loop of the paper: high-fidelity plant (ECEF, wind, actuators,
// sensors) -> the flight software (vtvl/flight_software.hpp: estimator,
// mission, observer, controller, backlash inverse) at 10 Hz, commands held between
// controller instants and applied after a compute delay; the reference of
// the scenario; fuel accounting; metrics of eqs. 18-20 and a stability verdict.
// With the controller file's actuator_compensation the gimbal commands pass a
// backlash inverse (sim/backlash_inverse.hpp) on their way to the plant; the
// NMPC, its u_prev and the disturbance observer see the commands before it,
// the EKF (which models the motor and the play) the commands after it.
// With nmpc_prediction_backlash (II-naive) the NMPC models the play itself;
// it then flies without the inverse (run_closed_loop switches it off; the
// scenario cases of vtvl/scenario_case.hpp configure both).
//
// Landing modes (scenario landing.mode, or ClosedLoopConfig::landing_mode):
// flight_test flies the shaped flight plan of vtvl/mission.hpp under the
// mission manager (take-off from the pad, terminal descent, touchdown
// detected from the sensors, idle, engine cut; the NMPC is not stepped after
// touchdown) on the plant with its ground contact; paper_compat flies Table
// 3's linear reference with the engines on to the end and no ground model
// (the vehicle hovers at z = 0), as the paper computes eqs. 18-20.
#pragma once
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "vtvl/controller.hpp"
#include "vtvl/flight_software.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/scenario.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl {

// Estimator and make_ekf_estimator: vtvl/flight_software.hpp.
// Perfect state feedback from the plant's truth (for tests and as a bound).
std::unique_ptr<Estimator> make_truth_estimator(const Plant& plant);

struct ClosedLoopConfig {
  std::string controller = "nmpc";  // "nmpc" | "pid"
  std::string estimator = "ekf";    // "ekf" | "truth"
  std::string nmpc_method = "";     // "" = the controller file's; "sqp" | "rti"
  PlantConfig plant;                // the plant in force (make_plant_config + Monte Carlo draws)
  bool draw_cg_offset = true;       // draw a CG offset within the scenario's bounds from the seed
  bool draw_landing_pad_height = true;  // draw the landing surface height within the scenario's bound
  std::string landing_mode;         // "" = the scenario's landing.mode; "flight_test" | "paper_compat"
  double compute_delay_s = 0.01;    // fixed delay from a controller instant to its command [s]
  bool measured_delay = false;      // apply the measured solve time instead (non-deterministic)
  double record_dt_s = 0.01;        // trajectory sample interval [s]
  double abort_position_error_m = 50.0;  // stop a diverged run early [m]
  bool keep_sensors = false;        // keep every sensor sample and command (flight logs)
  bool disturbance_observer = true; // offset-free NMPC: estimate the force/moment the model lacks
  // Gimbal excitation for identification flights (synthetic logs): a multisine of
  // amplitude A_i per axis, A_i (sin(2 pi 0.8 t + i) + sin(2 pi 1.9 t + 2i) + sin(2 pi 3.7 t + 3i)) / 3
  // with t from `gimbal_excitation_start_s`, added to every command the controller sends (the
  // plant and the logged command see it; the controller counters it as a disturbance). Zero: off.
  Vec3 gimbal_excitation_rad = Vec3::Zero();
  double gimbal_excitation_start_s = 0;
  // The gimbal backlash in the NMPC's prediction model (scenario case
  // "nmpc_prediction_includes": ["gimbal_backlash"], II-naive): half-widths
  // the vehicle file's (effects overriding), p_0 the estimator's play_rad().
  bool nmpc_prediction_backlash = false;
  double nmpc_prediction_backlash_smoothing = 0;  // its eps / hw; 0 = NmpcSettings' default
  // Asked once per controller step by the thread flying the run; true ends the run at once with
  // ClosedLoopStopped (the caller's cancel, shutdown or time limit). Empty: never asked.
  std::function<bool()> stop;
};

// Thrown by run_closed_loop when config.stop asked it to stop; what() gives the flight time.
struct ClosedLoopStopped : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ClosedLoopMetrics {
  double landing_error_xy_m = 0;       // eq. 18 at t_end [m]
  double fuel_used_kg = 0;             // eq. 19, positive [kg]
  double fuel_used_fraction = 0;       // fuel used / initial fuel [-]
  double rms_position_error_m = 0;     // eq. 20 [m]
  double min_fuel_kg = 0;              // lowest fuel on board [kg]
  double max_tilt_deg = 0;             // largest tilt of body +x from up [deg]
  double peak_gimbal_deg[3] = {0, 0, 0};  // largest |gimbal| per axis [deg]
  double max_body_rate_deg_s = 0;      // largest |omega| [deg/s]
  double max_position_error_m = 0;     // largest |p - p_ref| [m]
  double touchdown_speed_m_s = 0;      // largest down speed at touchdown [m/s]
  double final_vertical_speed_m_s = 0; // v_down at t_end [m/s]
  double qp_iterations_median = 0;     // per NMPC step
  double qp_iterations_p99 = 0;
  double sqp_iterations_median = 0;
  double sqp_iterations_p99 = 0;
  double solve_time_median_s = 0;      // NMPC wall time per step [s] (measured: not deterministic)
  double solve_time_p99_s = 0;
  int controller_failures = 0;         // steps whose command was a fallback
  bool stable = true;                  // all stability thresholds held
  std::string reason;                  // why not, when not
  double t_end_s = 0;                  // where the run ended [s]
  Vec3 cg_offset_m = Vec3::Zero();     // the plant's CG offset in this run [m]
  double landing_pad_height_m = 0;     // the landing surface above the take-off pad in this run [m]
  // Flight-test mode (NaN / false / -1 where not reached; all 0 in paper_compat):
  std::string landing_mode;            // "flight_test" | "paper_compat"
  bool touched_down = false;           // a first contact after lift-off happened
  double touchdown_time_s = NAN;       // first contact after lift-off [s]
  double touchdown_error_xy_m = NAN;   // eq. 18 at first contact: CG xy against the target [m]
  double touchdown_n_m = NAN;          // CG north at first contact [m]
  double touchdown_e_m = NAN;          // CG east at first contact [m]
  double rest_error_xy_m = NAN;        // eq. 18 at t_end, after settling [m]
  double touchdown_v_down_m_s = NAN;   // down speed at first contact [m/s]
  double touchdown_v_horizontal_m_s = NAN;  // horizontal speed at first contact [m/s]
  double touchdown_tilt_deg = NAN;     // tilt at first contact [deg]
  double touchdown_body_rate_deg_s = NAN;   // |omega| at first contact [deg/s]
  double detection_delay_s = NAN;      // the mission's touchdown detection after first contact [s]
  double max_body_rate_after_cut_deg_s = NAN;  // largest |omega| after the engines were cut [deg/s]
  bool tipped = false;                 // tilt above the stability limit after contact, or a foot unloaded > 1 s after the cut
  double takeoff_excursion_xy_m = 0;   // largest horizontal distance from the plan in the first 5 s [m]
  double fuel_to_touchdown_kg = NAN;   // fuel burnt to first contact [kg]
  double fuel_to_engines_off_kg = NAN; // fuel burnt to the cut [kg]
  double fuel_excess_over_hover_kg = NAN;  // fuel to the cut minus the hover burn over the same time [kg]
  double engines_off_time_s = NAN;     // when the engines were cut [s]
  std::string final_phase;             // the mission's phase at t_end
  std::string abort_reason;            // why the mission aborted, if it did
};

struct ClosedLoopResult {
  ClosedLoopMetrics metrics;
  std::vector<std::string> columns;  // trajectory column names
  std::vector<double> trajectory;    // row-major, columns.size() per row
  std::vector<int> qp_iterations;    // per NMPC step
  std::vector<int> sqp_iterations;   // per NMPC step
  std::vector<double> solve_time_s;  // per controller step
  std::vector<SensorSample> sensors; // all sensor samples (keep_sensors)
  std::vector<double> command_times_s;  // instants the applied command changed [s] (keep_sensors)
  std::vector<Input> commands;          // the command applied from each of those instants (keep_sensors)
  std::vector<Input> controller_commands;  // the controller's own command at each step, before the backlash inverse (keep_sensors)
  std::vector<double> engine_on_times_s;   // instants the engine switch changed, with its new state (keep_sensors)
  std::vector<bool> engine_on_states;
  std::vector<std::pair<double, std::string>> mission_events;  // (time, phase entered)
};

// Runs one flight of the scenario with this seed (noise, turbulence, CG draw).
ClosedLoopResult run_closed_loop(const VehicleParams& vehicle, const ControllerParams& controller,
                                 const ScenarioParams& scenario, const ClosedLoopConfig& config, std::uint64_t seed);

// The same flight with the flight software behind `fsw` (vtvl/flight_software_link.hpp): another
// process in software-in-the-loop (core/sil/). run_closed_loop is this with the in-process link, so a
// link that carries the calls exactly flies the same flight bit for bit. `fsw` must fly the landing
// mode the plant flies (InputError otherwise).
class FlightSoftwareLink;
ClosedLoopResult run_closed_loop_linked(const VehicleParams& vehicle, const ScenarioParams& scenario,
                                        const ClosedLoopConfig& config, std::uint64_t seed, FlightSoftwareLink& fsw);
// The flight software's configuration a closed-loop configuration flies with.
FlightSoftwareConfig flight_software_config(const ClosedLoopConfig& config, bool flight_test);

// The CG offset drawn for a seed: uniform within +-bounds per axis.
Vec3 draw_cg_offset(const Vec3& bounds_m, std::uint64_t seed);
// The landing surface height's dispersion drawn for a seed: uniform within +-bound.
double draw_landing_pad_height(double bound_m, std::uint64_t seed);

// Many flights on `threads` C++ threads (0 = all cores); results in seed order,
// identical for any thread count.
std::vector<ClosedLoopResult> run_closed_loop_batch(const VehicleParams& vehicle, const ControllerParams& controller,
                                                    const ScenarioParams& scenario, const ClosedLoopConfig& config,
                                                    const std::vector<std::uint64_t>& seeds, int threads,
                                                    bool keep_trajectories = false);

}  // namespace vtvl
