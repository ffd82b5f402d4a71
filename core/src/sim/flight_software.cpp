// The flight software composed in the closed loop's order (vtvl/flight_software.hpp).
#include "vtvl/flight_software.hpp"

#include <algorithm>
#include <cmath>

#include "control/nmpc_play.hpp"
#include "sim/backlash_inverse.hpp"
#include "sim/disturbance_observer.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/model.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/pid_ff.hpp"

namespace vtvl {

FlightSoftware::FlightSoftware() = default;
FlightSoftware::~FlightSoftware() = default;

Reference FlightSoftware::plan_reference() const {
  Reference r;
  for (int k = 0; k * 0.05 <= T_end_ + 2.0; ++k) r.waypoints.push_back({k * 0.05, plan_->position(k * 0.05)});
  return r;
}

void FlightSoftware::setup(const VehicleParams& vehicle, const ControllerParams& controller,
                           const ScenarioParams& scenario, const FlightSoftwareConfig& config,
                           std::unique_ptr<Estimator> estimator) {
  if (config.controller != "nmpc" && config.controller != "pid")
    throw InputError("", "controller", "must be \"nmpc\" or \"pid\", got \"" + config.controller + "\"");
  if (!config.nmpc_method.empty() && config.nmpc_method != "sqp" && config.nmpc_method != "rti")
    throw InputError("", "nmpc_method", "must be \"\", \"sqp\" or \"rti\", got \"" + config.nmpc_method + "\"");
  if (!std::isfinite(config.nmpc_max_solve_time_s) || config.nmpc_max_solve_time_s < 0)
    throw InputError("", "nmpc_max_solve_time_s", "must be finite and >= 0");
  if (!(scenario.simulation.controller_rate_hz > 0))
    throw InputError("", "simulation.controller_rate_hz", "must be > 0");
  vehicle_ = vehicle;
  controller_ = controller;
  config_ = config;
  scenario_reference_ = scenario.reference;
  Ts_ = 1.0 / scenario.simulation.controller_rate_hz;
  T_end_ = scenario.duration_s;
  model_ = std::make_unique<VehicleModel>(vehicle, kStandardGravity, false);
  plan_.reset();
  mission_.reset();
  nmpc_.reset();
  pid_.reset();
  observer_.reset();
  inverse_.reset();

  // Flight-test mode: the flight plan and the mission manager; the
  // controllers track the plan (as a dense piecewise-linear reference).
  if (config.flight_test) {
    const FlightPlanLimits lim{scenario.landing.max_speed_m_s, scenario.landing.max_acceleration_m_s2,
                               scenario.landing.terminal_descent_speed_m_s};
    plan_ = std::make_unique<FlightPlan>(scenario.reference, lim, controller.mission.terminal_descent_height_m,
                                         controller.mission.max_depth_below_target_m, T_end_,
                                         controller.mission.takeoff_hover_height_m, controller.mission.takeoff_hover_s);
    mission_ = std::make_unique<MissionManager>(controller.mission, vehicle.sensors);
    plan_ref_ = plan_reference();
    plan0_ = *plan_;
  }
  const Reference& ctrl_ref = config.flight_test ? plan_ref_ : scenario_reference_;

  if (config.controller == "nmpc") {
    NmpcSettings s = nmpc_settings(controller.nmpc);
    s.sample_time_s = Ts_;
    if (config.nmpc_method == "rti") s.method = NmpcMethod::rti;
    if (config.nmpc_method == "sqp") s.method = NmpcMethod::sqp;
    s.max_solve_time_s = config.nmpc_max_solve_time_s;
    if (config.nmpc_prediction_backlash) {
      s.prediction_backlash = true;
      s.prediction_backlash_half_width_rad = vehicle.effects.gimbal_backlash_half_width_rad
                                                 ? *vehicle.effects.gimbal_backlash_half_width_rad
                                                 : vehicle.backlash_half_width_rad;
      if (config.nmpc_prediction_backlash_smoothing > 0)
        s.prediction_backlash_smoothing = config.nmpc_prediction_backlash_smoothing;
    }
    // The soft floor follows the plan's descent below the target while contact is awaited.
    if (config.flight_test)
      s.position_down_max_m = std::max(s.position_down_max_m, plan_->target()(2) + controller.mission.max_depth_below_target_m);
    nmpc_ = std::make_unique<Nmpc>();
    nmpc_->setup(vehicle, s, &ctrl_ref);
  } else {
    pid_ = std::make_unique<PidFf>(vehicle, controller.pid_gains ? *controller.pid_gains : default_pid_gains(),
                                   controller.nmpc, ctrl_ref, Ts_);
  }
  if (nmpc_ && config.disturbance_observer) {
    obs_model_ = std::make_unique<VehicleModel>(vehicle, controller.nmpc.prediction_gravity_m_s2, false);
    observer_ = std::make_unique<DisturbanceObserver>(*obs_model_);
  }
  est_ = estimator ? std::move(estimator) : make_ekf_estimator(vehicle, controller);
  // Backlash inverse (controller file): the controller commands the gimbal side of the play, the
  // motor is sent past it. Its play widths are the EKF's (the vehicle file's, effects overriding).
  if (controller.compensation.gimbal_backlash_inverse) {
    const Vec3 hw = vehicle.effects.gimbal_backlash_half_width_rad ? *vehicle.effects.gimbal_backlash_half_width_rad
                                                                    : vehicle.backlash_half_width_rad;
    inverse_ = std::make_unique<BacklashInverse>(hw, vehicle.motor_travel_limits_rad, controller.compensation.dead_zone_rad);
  }
  n_eng_ = static_cast<double>(engine_mounts(vehicle).size());
  samples_.clear();
  samples_.reserve(config.sample_capacity);
  replanned_ = false;
  is_reset_ = false;
}

void FlightSoftware::reset(const State& x0, const Input& u0) {
  if (!est_) throw InputError("", "flight software", "reset before setup");
  is_reset_ = true;
  est_->reset(x0);
  fuel_believed_kg_ = vehicle_.fuel_initial_kg;
  x_est_ = x0;
  x_prev_est_ = x0;
  u_applied_ = u_pending_ = u_before_switch_ = u0;
  u_ctrl_prev_ = u_obs_prev_ = u_obs_before_switch_ = u0;
  if (inverse_) inverse_->reset(u0);
  t_last_switch_ = 0;
  steps_ = 0;
  engine_on_ = true;
  throttle_at_touchdown_ = 0;
  u_hold_ = u0;
  t_hold_ = 0;
  engine_hold_ = true;
  nmpc_stepped_ = non_finite_ = false;
  controller_time_s_ = 0;
  samples_.clear();
  if (nmpc_) {
    nmpc_->reset();
    nmpc_->set_disturbance(Vec3::Zero(), Vec3::Zero());
    nmpc_->set_play(Vec3::Zero());
  }
  if (pid_) pid_->reset();
  if (observer_) observer_->reset();
  if (mission_) mission_->reset();
  if (replanned_) {  // an abort replanned the last flight: back to the original plan (allocates)
    *plan_ = plan0_;
    plan_ref_ = plan_reference();
    if (nmpc_) nmpc_->set_reference(plan_ref_);
    if (pid_) pid_->set_reference(plan_ref_);
    replanned_ = false;
  }
}

void FlightSoftware::start_mission(double t_s) {
  if (mission_) mission_->start(t_s);
}

double FlightSoftware::mass_kg() const { return model_->mass_properties(fuel_believed_kg_).mass_kg; }

double FlightSoftware::mission_throttle(double t_s, double u) const {
  return mission_ && mission_->throttle_idle() ? throttle_at_touchdown_ * mission_->throttle_fraction(t_s) : u;
}

Input FlightSoftware::applied_command(double t_s) const {
  return t_s >= t_last_switch_ - 1e-12 ? u_pending_ : u_before_switch_;
}

Vec3 FlightSoftware::tracked_position(double t_s) const {
  return plan_ ? plan_->position(t_s) : scenario_reference_.position(t_s);
}

const Vec3& FlightSoftware::disturbance_force_ned_N() const {
  static const Vec3 zero = Vec3::Zero();
  return observer_ ? observer_->force_ned_N() : zero;
}

const Vec3& FlightSoftware::disturbance_moment_body_Nm() const {
  static const Vec3 zero = Vec3::Zero();
  return observer_ ? observer_->moment_body_Nm() : zero;
}

void FlightSoftware::sense(double t_s, const SensorSample* samples, std::size_t n) {
  // Fuel the controller believes in: the flow of the command it held, while the engines ran.
  if (engine_hold_) {
    const double flow = n_eng_ * (vehicle_.fuel_idle_kg_s + vehicle_.fuel_per_thrust_kg_per_N_s * u_hold_(iu::throttle) *
                                                                vehicle_.thrust_max_each_N);
    fuel_believed_kg_ -= flow * (t_s - t_hold_);
  }
  t_hold_ = t_s;
  if (n == 0) return;
  const std::size_t from = samples_.size();
  samples_.insert(samples_.end(), samples, samples + n);
  if (mission_) {
    const bool was_idle = mission_->throttle_idle();
    mission_->on_samples(samples_, from);
    if (!was_idle && mission_->throttle_idle()) throttle_at_touchdown_ = u_hold_(iu::throttle);
    engine_on_ = mission_->engine_on();
  }
}

const Input& FlightSoftware::actuate(double t_s) {
  u_hold_ = with_mission_throttle(t_s, t_s < t_last_switch_ - 1e-12 ? u_before_switch_ : u_pending_);
  t_hold_ = t_s;
  engine_hold_ = engine_on_;
  return u_hold_;
}

void FlightSoftware::control(double t_k) {
  u_applied_ = u_pending_;
  // Estimator update with everything sampled since the last instant.
  est_->update(t_k, u_before_switch_, t_last_switch_, u_applied_, samples_);
  samples_.clear();
  x_prev_est_ = x_est_;
  x_est_ = est_->state();
  if (mission_) {
    const MissionPhase before = mission_->phase();
    mission_->on_control_instant(t_k, x_est_, *plan_);
    if (mission_->phase() == MissionPhase::abort && before != MissionPhase::abort) {
      plan_ref_ = plan_reference();  // replanned: the controllers follow
      replanned_ = true;
      if (nmpc_) nmpc_->set_reference(plan_ref_);
      if (pid_) pid_->set_reference(plan_ref_);
    }
  }
  const bool active = !mission_ || mission_->controller_active();
  const double mass = mass_kg();
  // The observer holds its estimate from the terminal descent on: the feet's
  // reaction on a pad below the start height is no disturbance to learn.
  const bool observer_holds =
      mission_ && mission_->phase() != MissionPhase::takeoff && mission_->phase() != MissionPhase::flight;
  // The take-off learns the CG offset's moment fast (mission block), then the flight gain.
  if (observer_ && mission_)
    observer_->set_moment_gain(t_k < controller_.mission.takeoff_observer_s ? controller_.mission.takeoff_observer_moment_gain
                                                                             : DisturbanceObserverSettings{}.moment_gain);
  if (observer_ && steps_ > 0 && !observer_holds) {
    // The observer's model has no backlash: it sees the gimbal-side commands (before the inverse).
    // Until the mission detects lift-off the feet carry weight: the force holds, the moment
    // learns (the CG offset's moment turns the vehicle about the unloading feet).
    const bool airborne = !mission_ || mission_->phase() == MissionPhase::flight;
    observer_->update(t_k - Ts_, x_prev_est_, u_obs_before_switch_, t_last_switch_, u_obs_prev_, t_k, x_est_, mass,
                      airborne);
    nmpc_->set_disturbance(observer_->force_ned_N(), observer_->moment_body_Nm());
  }
  ++steps_;
  // Controller.
  Vec3 play_est = Vec3::Zero();
  nmpc_stepped_ = false;
  const auto t0 = std::chrono::steady_clock::now();
  Input u_new;
  if (!active) {
    // After touchdown: the gimbal holds its command, the throttle ramps down (actuate).
    u_new = u_ctrl_prev_;
  } else if (nmpc_) {
    if (config_.nmpc_prediction_backlash) {
      play_est = est_->play_rad();
      nmpc_->set_play(play_est);
    }
    nmpc_->step(t_k, x_est_, u_ctrl_prev_, mass, u_new);
    nmpc_stepped_ = true;
  } else {
    u_new = pid_->step(t_k, x_est_, mass);
  }
  controller_time_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  non_finite_ = !u_new.allFinite();
  if (non_finite_) u_new = u_applied_;
  u_ctrl_prev_ = u_new;
  u_obs_before_switch_ = u_obs_prev_;
  u_obs_prev_ = u_new;
  // II-naive: the observer sees what the NMPC's model feeds its servo, the
  // play v_0 = g(p_0, u) of the command against the play estimate.
  if (nmpc_ && config_.nmpc_prediction_backlash) {
    const NmpcSettings& ns = nmpc_->settings();
    for (int i = 0; i < 3; ++i) {
      double dp, du;
      const double hw = ns.prediction_backlash_half_width_rad(i);
      u_obs_prev_(iu::gimbal + i) =
          nmpc::smooth_play(play_est(i), u_new(iu::gimbal + i), hw, ns.prediction_backlash_smoothing * hw, dp, du);
    }
  }
  u_pending_ = inverse_ ? inverse_->apply(u_new) : u_new;
  if (config_.gimbal_excitation_rad.squaredNorm() > 0 && t_k >= config_.gimbal_excitation_start_s) {
    const double te = t_k - config_.gimbal_excitation_start_s;
    for (int i = 0; i < 3; ++i) {
      const double di = static_cast<double>(i);
      u_pending_(iu::gimbal + i) += config_.gimbal_excitation_rad(i) *
                                    (std::sin(2 * kPi * 0.8 * te + di) + std::sin(2 * kPi * 1.9 * te + 2 * di) +
                                     std::sin(2 * kPi * 3.7 * te + 3 * di)) / 3.0;
    }
  }
}

void FlightSoftware::send(double t_apply_s) {
  u_before_switch_ = u_applied_;
  t_last_switch_ = t_apply_s;
}

}  // namespace vtvl
