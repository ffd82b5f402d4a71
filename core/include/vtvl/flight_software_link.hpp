// What the closed loop sees of the flight software: the link between the
// plant's side of a tick and the flight software's side. In process the link
// is the FlightSoftware itself (make_local_link); in software-in-the-loop the
// flight software runs in another process and the link carries the same calls
// as messages (core/sil/plant_link.hpp, over LCM). The closed loop
// (run_closed_loop_linked) makes the same calls in the same order either way:
//
//   reset(x0, u0)      the estimate and trim to start from; status() at t = 0
//   start_mission(0)   take-off
//   per control tick k, at t_k:
//     control(t_k)     the control instant's report (NMPC statistics, command)
//     send(t_switch)   the command applies from t_switch (the compute delay)
//     per plant segment [t, t_to]:
//       engine_on(), actuate(t)   what the actuators hold over the segment
//       sense(t_to, samples)      the samples of the segment; status() at t_to
//
// status() is what the flight software reports once it has read the samples
// up to t (its telemetry): estimate, believed mass, the commands in force and
// where it steers, the mission's phase. All doubles cross the link exactly.
#pragma once
#include <cstddef>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "vtvl/flight_software.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/types.hpp"

namespace vtvl {

struct FlightSoftwareStatus {
  double t_s = 0;
  State estimate = State::Zero();
  double mass_kg = 0;                 // the controller's mass [kg]
  Input applied = Input::Zero();      // the command in force at t, before the mission's throttle ramp
  double applied_throttle = 0;        // its throttle with the ramp
  Input pending = Input::Zero();      // the last control instant's motor command, ramp applied at t
  Vec3 tracked = Vec3::Zero();        // where the controllers are sent at t [m]
  int phase = -1;                     // MissionPhase; -1 outside flight-test mode
  bool engine_on = true;
};

struct ControlReport {
  double t_s = 0;                     // the control instant
  bool nmpc_stepped = false;
  int qp_iterations = 0, sqp_iterations = 0;
  bool optimized = true;              // the NMPC's command was optimised (not a fallback)
  double controller_time_s = 0;       // wall time of the controller [s]
  bool non_finite = false;            // the controller's command was not finite (held)
  Input controller_command = Input::Zero();  // before the backlash inverse
};

struct MissionSummary {
  Vec3 target = Vec3::Zero();         // the flight plan's target [m]
  double touchdown_detected_s = -1;
  std::string phase;                  // the phase at the end
  std::string abort_reason;
  std::vector<std::pair<double, std::string>> events;  // (time, phase entered)
};

class FlightSoftwareLink {
 public:
  virtual ~FlightSoftwareLink() = default;
  virtual bool flight_test() const = 0;  // the mission manager flies (flight-test mode)
  virtual void reset(const State& x0, const Input& u0) = 0;
  virtual void start_mission(double t_s) = 0;
  virtual const ControlReport& control(double t_k) = 0;
  virtual void send(double t_apply_s) = 0;
  virtual bool engine_on() const = 0;
  virtual const Input& actuate(double t_s) = 0;
  virtual void sense(double t_s, const SensorSample* samples, std::size_t n) = 0;
  virtual const FlightSoftwareStatus& status() const = 0;
  virtual MissionSummary mission_summary() const = 0;  // flight-test mode
};

// The in-process link: `fsw` (set up) called directly.
std::unique_ptr<FlightSoftwareLink> make_local_link(FlightSoftware& fsw);

// The status of `fsw` at t (what the local link and the C API's vtvl_fsw_status report).
void flight_software_status(const FlightSoftware& fsw, double t_s, FlightSoftwareStatus& out);

}  // namespace vtvl
