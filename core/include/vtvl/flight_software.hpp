// The flight software of the closed loop as one component: what the vehicle's
// computer runs, composed in the order the closed loop uses it. The closed
// loop (vtvl/closed_loop.hpp) flies with it and the C handle vtvl_fsw
// (vtvl/vtvl.h) wraps it, so both run the same code.
//
// Three entry points, at the rates they run on a vehicle:
//   sense(t, samples)    sensor rate: the fuel burnt by the command held since
//                        the last call up to t (the controller's own mass
//                        bookkeeping), then the mission manager reads the new
//                        samples (touchdown, engine cut); the samples are
//                        buffered for the estimator;
//   control(t)           controller rate, at the control instant t:
//                        estimator update (the buffered samples and the
//                        commands applied meanwhile) -> mission manager (phase,
//                        abort and replan) -> disturbance observer -> NMPC (or
//                        PID+FF; after touchdown the last command is held) ->
//                        backlash inverse -> identification excitation; then
//                        send(t_apply): the new command is applied from t_apply
//                        (the compute delay); step(t, t_apply) = both;
//   actuate(t)           actuator rate: the command in force at t (the old one
//                        until t_apply, then the new one) with the mission's
//                        throttle ramp after touchdown, and the engine switch;
//                        held until the next call.
//
// The NMPC, its u_prev and the observer see the controller's commands (before
// the backlash inverse); the estimator sees the commands applied (after it).
// In flight-test mode (the scenario's landing.mode, or the caller's choice) the
// controllers track the shaped flight plan under the mission manager
// (vtvl/mission.hpp); else the scenario's reference, engines on throughout.
//
// Lifecycle: setup() allocates; reset(), sense() (up to the sample capacity),
// control(), send() and actuate() allocate nothing, except the one-off replan
// of an abort (a new plan and reference) and a PID controller's step.
#pragma once
#include <chrono>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "vtvl/controller.hpp"
#include "vtvl/mission.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/scenario.hpp"
#include "vtvl/types.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl {

class Nmpc;
class PidFf;
class VehicleModel;
class DisturbanceObserver;
class BacklashInverse;

// State estimation as the flight software sees it.
class Estimator {
 public:
  virtual ~Estimator() = default;
  virtual void reset(const State& x0) = 0;
  // All sensor samples since the last update, and the commands applied
  // meanwhile: u_before until t_switch, u_after from then on.
  virtual void update(double t_s, const Input& u_before, double t_switch_s, const Input& u_after,
                      const std::vector<SensorSample>& samples) = 0;
  virtual State state() const = 0;  // 21-state in the controller's convention
  // Gimbal side of the backlash per axis [rad] (the NMPC's p_0 when its
  // prediction models the play, II-naive). Default: the gimbal angles.
  virtual Vec3 play_rad() const { return state().segment<3>(ix::gimbal); }
};

// The EKF of section 3 with the controller file's process model.
std::unique_ptr<Estimator> make_ekf_estimator(const VehicleParams& v, const ControllerParams& c);

struct FlightSoftwareConfig {
  std::string controller = "nmpc";       // "nmpc" | "pid"
  std::string nmpc_method;               // "" = the controller file's; "sqp" | "rti"
  bool flight_test = true;               // the flight plan and the mission manager (else the scenario's reference)
  bool disturbance_observer = true;      // offset-free NMPC: estimate the force/moment the model lacks
  double nmpc_max_solve_time_s = 0.05;   // the NMPC's wall-time cap per step; 0 = none (deterministic) [s]
  bool nmpc_prediction_backlash = false; // II-naive: the play in the NMPC's prediction
  double nmpc_prediction_backlash_smoothing = 0;  // its eps / hw; 0 = NmpcSettings' default
  Vec3 gimbal_excitation_rad = Vec3::Zero();      // identification multisine amplitude per axis [rad] (0: off)
  double gimbal_excitation_start_s = 0;           // its start [s]
  std::size_t sample_capacity = 4096;    // samples buffered between control instants without allocating [-]
};

class FlightSoftware {
 public:
  FlightSoftware();
  ~FlightSoftware();
  FlightSoftware(const FlightSoftware&) = delete;
  FlightSoftware& operator=(const FlightSoftware&) = delete;

  // Builds every part. `estimator`: null = the EKF of the controller file.
  // Throws vtvl::InputError on bad settings.
  void setup(const VehicleParams& vehicle, const ControllerParams& controller, const ScenarioParams& scenario,
             const FlightSoftwareConfig& config, std::unique_ptr<Estimator> estimator = nullptr);
  // Starts from the estimate x0 with the command u0 in force (the trim the
  // vehicle starts with); the mission stays on the pad until start_mission().
  void reset(const State& x0, const Input& u0);
  void start_mission(double t_s);  // take-off (flight-test mode)
  bool is_setup() const { return est_ != nullptr; }
  bool is_reset() const { return is_reset_; }  // reset() since setup(): control() may run

  void sense(double t_s, const SensorSample* samples, std::size_t n);
  void control(double t_s);
  void send(double t_apply_s);
  void step(double t_s, double t_apply_s) {
    control(t_s);
    send(t_apply_s);
  }
  // The command to hold from t_s (throttle ramp applied) and the engine switch.
  const Input& actuate(double t_s);
  bool engine_on() const { return engine_on_; }

  // What the last control instant produced and what is in force.
  const State& estimate() const { return x_est_; }
  const Input& controller_command() const { return u_ctrl_prev_; }  // before the backlash inverse
  const Input& pending_command() const { return u_pending_; }       // after it (the motor command)
  Input applied_command(double t_s) const;  // without the throttle ramp
  // The mission's throttle at t for a throttle command u (u until touchdown, then the ramp to idle).
  double mission_throttle(double t_s, double u) const;
  Input with_mission_throttle(double t_s, Input u) const {
    u(iu::throttle) = mission_throttle(t_s, u(iu::throttle));
    return u;
  }
  bool nmpc_stepped() const { return nmpc_stepped_; }          // the last control() stepped the NMPC
  bool command_non_finite() const { return non_finite_; }      // the controller's command was not finite (held)
  double controller_time_s() const { return controller_time_s_; }  // wall time of the controller alone [s]
  double mass_kg() const;                                      // the controller's mass (believed fuel) [kg]
  double fuel_kg() const { return fuel_believed_kg_; }
  double sample_time_s() const { return Ts_; }

  const Nmpc* nmpc() const { return nmpc_.get(); }
  const MissionManager* mission() const { return mission_.get(); }  // null outside flight-test mode
  const FlightPlan* plan() const { return plan_.get(); }
  // Where the controllers are sent at t: the plan (flight test) or the reference.
  Vec3 tracked_position(double t_s) const;
  const Vec3& disturbance_force_ned_N() const;
  const Vec3& disturbance_moment_body_Nm() const;

 private:
  Reference plan_reference() const;

  VehicleParams vehicle_;
  ControllerParams controller_;
  FlightSoftwareConfig config_;
  Reference scenario_reference_;
  double Ts_ = 0.1, T_end_ = 0;
  std::unique_ptr<VehicleModel> model_;      // mass bookkeeping
  std::unique_ptr<FlightPlan> plan_;
  FlightPlan plan0_;                         // the plan before any replan (reset restores it)
  bool replanned_ = false;
  bool is_reset_ = false;
  std::unique_ptr<MissionManager> mission_;
  Reference plan_ref_;
  std::unique_ptr<Nmpc> nmpc_;
  std::unique_ptr<PidFf> pid_;
  std::unique_ptr<VehicleModel> obs_model_;
  std::unique_ptr<DisturbanceObserver> observer_;
  std::unique_ptr<Estimator> est_;
  std::unique_ptr<BacklashInverse> inverse_;
  std::vector<SensorSample> samples_;        // since the last control instant
  double n_eng_ = 1;
  double fuel_believed_kg_ = 0;
  State x_est_ = State::Zero(), x_prev_est_ = State::Zero();
  Input u_applied_ = Input::Zero(), u_pending_ = Input::Zero(), u_before_switch_ = Input::Zero();
  Input u_ctrl_prev_ = Input::Zero(), u_obs_prev_ = Input::Zero(), u_obs_before_switch_ = Input::Zero();
  double t_last_switch_ = 0;
  long steps_ = 0;
  bool engine_on_ = true;
  double throttle_at_touchdown_ = 0;
  Input u_hold_ = Input::Zero();             // what actuate() last returned
  double t_hold_ = 0;
  bool engine_hold_ = true;
  bool nmpc_stepped_ = false, non_finite_ = false;
  double controller_time_s_ = 0;
};

}  // namespace vtvl
