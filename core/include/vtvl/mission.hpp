// The flight software beside the EKF and the NMPC: the flight plan a test
// flight flies and the mission manager that sequences it.
//
// FlightPlan (flight-test mode): the scenario's waypoints shaped to what the
// vehicle can fly. It first climbs vertically from the pad to the take-off
// hover height and hovers there (the observer learns the CG offset's moment
// away from the ground and at a standstill), then flies the waypoints. Every
// leg but the last is a minimum-jerk move (zero
// velocity and acceleration at both ends; peak speed 1.875 D/T, peak
// acceleration 5.774 D/T^2), as long as the schedule allows and longer where
// the speed or acceleration limit needs it, after which the plan catches up
// with the schedule. The last leg is the landing approach: it accelerates at
// the acceleration limit to a cruise speed (the schedule's mean speed, within
// [touchdown speed, speed limit]), and over the last `terminal_descent_height`
// before the target its speed blends linearly in distance to the touchdown
// speed, which it keeps past the target (the landing surface's height is not
// known) down to `max_depth_below_target` below it. Table 3's linear
// interpolation (3 m in 1 s, beyond a thrust-to-weight of 1.14) stays the
// paper_compat reference (Reference in scenario.hpp).
//
// MissionManager: phases pad -> take-off -> flight -> terminal descent ->
// touchdown -> engines off -> landed, and abort. It reads only what the
// vehicle measures (leg switches, altimeter, gyro at the IMU rate) and the
// EKF's estimate at the control instants, never the simulation's truth:
//   - take-off -> flight: every leg switch open and the altimeter above
//     liftoff_altimeter_m, both held for touchdown_debounce_s;
//   - flight -> terminal descent: the plan enters its terminal descent;
//   - terminal descent (or abort) -> touchdown: at least
//     touchdown_leg_switches_min switches closed and the altimeter below
//     touchdown_altimeter_max_m (or below its minimum range), held for
//     touchdown_debounce_s at the IMU rate; or, a descent stalled on the
//     feet (the thrust near the weight, every switch open), the altimeter
//     at contact and the EKF's descent rate (at the last control instant)
//     below touchdown_stall_speed_m_s, held touchdown_stall_s; from then on the NMPC is not
//     stepped, the gimbal holds its command (its moment and the CG offset's
//     both scale with the thrust, so the balance holds as the thrust falls)
//     and the throttle ramps from its value at touchdown to idle over
//     throttle_ramp_s (the weight passes to the feet gradually, no drop);
//   - touchdown -> engines off: idle_time_s after touchdown the engines are cut;
//   - engines off -> landed: the gyro's rate below 3 deg/s for 0.5 s;
//   - abort: from the EKF's tilt, body rate or position error against the
//     plan, beyond the mission block's limits, in flight or terminal descent.
//     Its action: "land_here" (a vertical descent at the touchdown speed from
//     where the vehicle is, then the normal touchdown and cut), "hold" (hover
//     where it is), or "cut" (cut the engines at once if the altimeter reads
//     below cut_below_height_m, else land here).
#pragma once
#include <string>
#include <utility>
#include <vector>

#include "vtvl/controller.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/scenario.hpp"
#include "vtvl/types.hpp"

namespace vtvl {

// MissionParams: the controller file's "mission" block (vtvl/controller.hpp).

// The scenario's flight-test limits of the plan.
struct FlightPlanLimits {
  double max_speed_m_s = 1.0;                 // along the path [m/s]
  double max_acceleration_m_s2 = 0.5;         // along the path [m/s^2]
  double touchdown_speed_m_s = 0.3;           // terminal descent speed at contact [m/s]
};

class FlightPlan {
 public:
  FlightPlan() = default;
  // The flight-test plan of `waypoints` over [0, duration_s].
  FlightPlan(const Reference& waypoints, const FlightPlanLimits& limits, double terminal_descent_height_m,
             double max_depth_below_target_m, double duration_s, double takeoff_hover_height_m = 0,
             double takeoff_hover_s = 0);
  Vec3 position(double t_s) const;  // [m]
  Vec3 velocity(double t_s) const;  // [m/s]
  const Vec3& target() const { return target_; }            // the last waypoint [m]
  double terminal_descent_start_s() const { return t_terminal_; }  // when the blend region begins [s]
  double arrival_s() const { return t_arrival_; }            // when the plan reaches the target [s]
  // Replans from t_s: a vertical descent at the touchdown speed from p
  // (accelerating at the limit), down to max depth below the target's height.
  void land_here(double t_s, const Vec3& p);
  // Replans from t_s: hover at p.
  void hold(double t_s, const Vec3& p);

 private:
  void append_until(double t_s);
  static constexpr double kDt = 0.01;  // table step [s]
  std::vector<Vec3> p_, v_;            // at t = k kDt
  Vec3 target_ = Vec3::Zero();
  double t_terminal_ = 0, t_arrival_ = 0, t_end_ = 0;
  FlightPlanLimits lim_;
  double depth_ = 0.3;
};

enum class MissionPhase : int { pad = 0, takeoff, flight, terminal_descent, touchdown, engines_off, landed, abort };
const char* to_string(MissionPhase p);

class MissionManager {
 public:
  MissionManager(const MissionParams& params, const SensorParams& sensors);
  void reset();  // pad
  // The mission starts (t = 0): take-off.
  void start(double t_s);
  // Feeds sensor samples (time-ordered, new since the last call).
  void on_samples(const std::vector<SensorSample>& samples, size_t from);
  // At a control instant: the EKF's state and the plan's reference now; the
  // plan may be replanned by an abort.
  void on_control_instant(double t_s, const State& x_est, FlightPlan& plan);

  MissionPhase phase() const { return phase_; }
  bool engine_on() const { return engine_on_; }
  bool controller_active() const;       // the NMPC is stepped (not after touchdown)
  bool throttle_idle() const { return idle_; }
  // The fraction of the touchdown throttle commanded at t (1 before touchdown, 0 at idle).
  double throttle_fraction(double t_s) const;
  double touchdown_detected_s() const { return t_touchdown_; }  // -1 until detected [s]
  double engines_off_s() const { return t_engines_off_; }       // -1 until cut [s]
  const std::string& abort_reason() const { return abort_reason_; }
  const std::vector<std::pair<double, MissionPhase>>& events() const { return events_; }

 private:
  void enter(MissionPhase p, double t_s);
  void detect_touchdown(double t_s);
  MissionParams p_;
  SensorParams s_;
  MissionPhase phase_ = MissionPhase::pad;
  bool engine_on_ = true, idle_ = false;
  int legs_closed_ = 0;           // switches closed in the last leg sample
  double altimeter_m_ = 1e9;      // last altimeter reading (valid), or below range
  bool altimeter_valid_ = false;
  double cond_since_ = -1;        // since when the phase's contact condition holds [s]
  double stall_since_ = -1;       // since when the descent has stalled at altimeter contact [s]
  double v_down_est_ = 0;         // the EKF's descent rate at the last control instant [m/s]
  double calm_since_ = -1;        // since when the gyro is calm (engines off) [s]
  double t_touchdown_ = -1, t_engines_off_ = -1, t_idle_ = -1;
  bool aborted_ = false;
  std::string abort_reason_;
  std::vector<std::pair<double, MissionPhase>> events_;
};

}  // namespace vtvl
