// The 10 Hz closed loop: the plant flown by the flight software (vtvl/flight_software.hpp)
// through the link of vtvl/flight_software_link.hpp (in process, or another process).
#include "vtvl/closed_loop.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <random>
#include <sstream>
#include <thread>

#include "vtvl/errors.hpp"
#include "vtvl/flight_software.hpp"
#include "vtvl/flight_software_link.hpp"
#include "vtvl/mission.hpp"
#include "vtvl/model.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/scenario_case.hpp"
#include "vtvl/quaternion.hpp"
#include "vtvl/seeds.hpp"

namespace vtvl {

namespace {

class TruthEstimator : public Estimator {
 public:
  explicit TruthEstimator(const Plant& p) : plant_(p) {}
  void reset(const State&) override {}
  void update(double, const Input&, double, const Input&, const std::vector<SensorSample>&) override {}
  State state() const override {
    const PlantTruth t = plant_.truth();
    State x;
    x.segment<4>(ix::q) = t.q_body_to_ned;
    x.segment<3>(ix::omega) = t.omega_body_rad_s;
    x.segment<3>(ix::pos) = t.position_ned_m;
    x.segment<3>(ix::vel) = t.velocity_ned_m_s;
    x.segment<3>(ix::gimbal) = t.thrust_axis_rad;
    x.segment<3>(ix::gimbal_rate) = t.gimbal_rate_rad_s;
    x(ix::throttle) = t.throttle_state;
    x(ix::throttle_rate) = t.throttle_state_rate;
    return x;
  }
  Vec3 play_rad() const override { return plant_.truth().gimbal_rad; }

 private:
  const Plant& plant_;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = p * (static_cast<double>(v.size()) - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

const std::vector<std::string>& trajectory_columns() {
  static const std::vector<std::string> c = {
      "time_s", "pos_n_m", "pos_e_m", "pos_d_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s", "att_qw", "att_qx",
      "att_qy", "att_qz", "omega_x_rad_s", "omega_y_rad_s", "omega_z_rad_s", "gimbal_x_rad", "gimbal_y_rad",
      "gimbal_z_rad", "thrust_axis_x_rad", "thrust_axis_y_rad", "thrust_axis_z_rad", "thrust_N", "fuel_kg",
      "ref_n_m", "ref_e_m", "ref_d_m", "cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad", "cmd_throttle",
      "est_pos_n_m", "est_pos_e_m", "est_pos_d_m", "est_vel_n_m_s", "est_vel_e_m_s", "est_vel_d_m_s",
      "wind_n_m_s", "wind_e_m_s", "wind_d_m_s", "tilt_deg", "on_ground", "controller_mass_kg", "plan_n_m",
      "plan_e_m", "plan_d_m", "phase", "engine_on"};
  return c;
}

}  // namespace

std::unique_ptr<Estimator> make_truth_estimator(const Plant& plant) { return std::make_unique<TruthEstimator>(plant); }

Vec3 draw_cg_offset(const Vec3& bounds_m, std::uint64_t seed) {
  std::mt19937_64 rng(split_seed(seed, 107));  // stream 107: the CG draw (the plant uses 0-7)
  Vec3 o;
  for (int i = 0; i < 3; ++i) {
    const double u = static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);  // [0, 1), portable
    o(i) = bounds_m(i) * (2 * u - 1);
  }
  return o;
}

double draw_landing_pad_height(double bound_m, std::uint64_t seed) {
  std::mt19937_64 rng(split_seed(seed, 108));  // stream 108: the landing surface height
  const double u = static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
  return bound_m * (2 * u - 1);
}

namespace {

void check_config(const ClosedLoopConfig& config) {
  if (config.controller != "nmpc" && config.controller != "pid")
    throw InputError("", "controller", "must be \"nmpc\" or \"pid\", got \"" + config.controller + "\"");
  if (config.estimator != "ekf" && config.estimator != "truth")
    throw InputError("", "estimator", "must be \"ekf\" or \"truth\", got \"" + config.estimator + "\"");
  if (!config.landing_mode.empty() && config.landing_mode != "flight_test" && config.landing_mode != "paper_compat")
    throw InputError("", "landing_mode", "must be \"flight_test\" or \"paper_compat\", got \"" + config.landing_mode + "\"");
}

std::string landing_mode_of(const ScenarioParams& scenario, const ClosedLoopConfig& config) {
  return config.landing_mode.empty() ? scenario.landing.mode : config.landing_mode;
}

// The plant in force for this seed: the landing mode's ground, the Monte Carlo draws, the tolerances.
PlantConfig plant_config_for(const ScenarioParams& scenario, const ClosedLoopConfig& config, bool flight_test,
                             std::uint64_t seed) {
  PlantConfig pc = config.plant;
  if (!flight_test) pc.ground = false;  // paper_compat: no ground model, the vehicle hovers at z = 0
  if (config.draw_cg_offset) pc.cg_offset_m += draw_cg_offset(scenario.disturbances.cg_offset_bounds_m, seed);
  pc.landing_surface_height_m = scenario.landing.pad_height_m;
  if (config.draw_landing_pad_height)
    pc.landing_surface_height_m += draw_landing_pad_height(scenario.disturbances.landing_pad_height_bound_m, seed);
  pc.rtol = scenario.simulation.relative_tolerance;
  pc.atol = scenario.simulation.absolute_tolerance;
  return pc;
}

// The flight: the plant's side of every tick, the flight software behind `fsw`.
ClosedLoopResult fly(const VehicleParams& vehicle, const ScenarioParams& scenario, const ClosedLoopConfig& config,
                     const std::string& mode, const PlantConfig& pc, Plant& plant, FlightSoftwareLink& fsw) {
  ClosedLoopResult res;
  res.columns = trajectory_columns();
  ClosedLoopMetrics& M = res.metrics;
  M.cg_offset_m = pc.cg_offset_m;
  M.landing_pad_height_m = pc.landing_surface_height_m;
  M.landing_mode = mode;

  const double Ts = 1.0 / scenario.simulation.controller_rate_hz;
  const double T_end = scenario.duration_s;
  const VehicleModel model(vehicle, kStandardGravity, false);
  const bool mission = fsw.flight_test();
  const double n_eng = static_cast<double>(engine_mounts(vehicle).size());
  const FlightSoftwareStatus& fs = fsw.status();  // after the last sense (or reset)
  PlantTruth tr0 = plant.truth();
  State x0;
  x0 << tr0.q_body_to_ned, tr0.omega_body_rad_s, tr0.position_ned_m, tr0.velocity_ned_m_s, tr0.thrust_axis_rad,
      tr0.gimbal_rate_rad_s, tr0.throttle_state, tr0.throttle_state_rate;
  Input u0 = Input::Zero();
  u0(iu::throttle) = plant.state()(px::cmd + 3);  // the trim the plant starts with
  fsw.reset(x0, u0);
  if (config.keep_sensors) {
    res.command_times_s.push_back(0.0);
    res.commands.push_back(u0);
  }

  std::vector<SensorSample> samples;
  double rms_acc = 0;
  double last_rec_t = -1;
  M.min_fuel_kg = vehicle.fuel_initial_kg;
  const StabilityThresholds& S = scenario.stability;
  auto fail = [&](const std::string& why, double t) {
    if (!M.stable) return;
    M.stable = false;
    std::ostringstream o;
    o.precision(4);
    o << why << " at t = " << t << " s";
    M.reason = o.str();
  };
  auto record = [&](const PlantTruth& t, double ctrl_mass) {
    const State& x_est = fs.estimate;
    const Input& u_applied = fs.applied;
    const Vec3 ref = scenario.reference.position(t.t_s);
    const Vec3& pl = fs.tracked;
    const double tilt = rad2deg(tilt_from_vertical(t.q_body_to_ned));
    const double row[] = {t.t_s, t.position_ned_m(0), t.position_ned_m(1), t.position_ned_m(2), t.velocity_ned_m_s(0),
                          t.velocity_ned_m_s(1), t.velocity_ned_m_s(2), t.q_body_to_ned(0), t.q_body_to_ned(1),
                          t.q_body_to_ned(2), t.q_body_to_ned(3), t.omega_body_rad_s(0), t.omega_body_rad_s(1),
                          t.omega_body_rad_s(2), t.gimbal_rad(0), t.gimbal_rad(1), t.gimbal_rad(2), t.thrust_axis_rad(0),
                          t.thrust_axis_rad(1), t.thrust_axis_rad(2), t.thrust_total_N, t.fuel_kg, ref(0), ref(1), ref(2),
                          u_applied(0), u_applied(1), u_applied(2), fs.applied_throttle,
                          x_est(ix::pos), x_est(ix::pos + 1),
                          x_est(ix::pos + 2), x_est(ix::vel), x_est(ix::vel + 1), x_est(ix::vel + 2), t.wind_ned_m_s(0),
                          t.wind_ned_m_s(1), t.wind_ned_m_s(2), tilt, t.on_ground ? 1.0 : 0.0, ctrl_mass, pl(0), pl(1),
                          pl(2), mission ? static_cast<double>(fs.phase) : -1.0,
                          t.engine_on ? 1.0 : 0.0};
    res.trajectory.insert(res.trajectory.end(), std::begin(row), std::end(row));
  };
  // Metrics accumulate at the record rate (eq. 20 by the trapezoidal rule).
  double prev_err2 = 0;
  // Flight-test bookkeeping: hover burn, the cut, unloaded feet, rates after the cut.
  const double n_feet = static_cast<double>(vehicle.landing_gear.feet_body_m.size());
  double hover_fuel = 0, unloaded_since = -1, max_rate_after_cut = 0;
  bool cut_seen = false;
  double fuel_at_cut = NAN, t_cut = NAN;
  const double g_site = gravity_ecef(plant.frame().origin_ecef_m).norm();
  auto observe = [&](const PlantTruth& t, double ctrl_mass) {
    const Vec3 ref = scenario.reference.position(t.t_s);
    const double err_paper = (t.position_ned_m - ref).norm();  // eq. 20 against Table 3
    const double err = (t.position_ned_m - fs.tracked).norm();
    const double dt_rec = last_rec_t >= 0 ? t.t_s - last_rec_t : 0.0;
    if (last_rec_t >= 0) rms_acc += 0.5 * (prev_err2 + err_paper * err_paper) * dt_rec;
    prev_err2 = err_paper * err_paper;
    last_rec_t = t.t_s;
    if (mission) {
      if (t.engine_on) {
        // hover burn at the true mass: n idle + per-thrust x weight
        const MassProperties mpt = model.mass_properties(std::max(0.0, t.fuel_kg));
        hover_fuel += dt_rec * (n_eng * vehicle.fuel_idle_kg_s + vehicle.fuel_per_thrust_kg_per_N_s * mpt.mass_kg * g_site);
      } else {
        if (!cut_seen) {
          cut_seen = true;
          fuel_at_cut = vehicle.fuel_initial_kg - t.fuel_kg;
          t_cut = t.t_s;
        }
        max_rate_after_cut = std::max(max_rate_after_cut, rad2deg(t.omega_body_rad_s.norm()));
        bool unloaded = false;
        for (int k = 0; k < static_cast<int>(n_feet); ++k) unloaded = unloaded || t.foot_normal_N[k] <= 0.0;
        if (unloaded) {
          if (unloaded_since < 0) unloaded_since = t.t_s;
          if (t.t_s - unloaded_since > 1.0) M.tipped = true;
        } else {
          unloaded_since = -1;
        }
      }
      if (plant.contact().has_first_touchdown && tilt_from_vertical(t.q_body_to_ned) > S.max_tilt_rad) M.tipped = true;
      if (t.t_s <= 5.0 + 1e-9)
        M.takeoff_excursion_xy_m = std::max(M.takeoff_excursion_xy_m, (t.position_ned_m - fs.tracked).head<2>().norm());
    }
    const double tilt = tilt_from_vertical(t.q_body_to_ned);
    M.max_tilt_deg = std::max(M.max_tilt_deg, rad2deg(tilt));
    M.max_body_rate_deg_s = std::max(M.max_body_rate_deg_s, rad2deg(t.omega_body_rad_s.norm()));
    M.max_position_error_m = std::max(M.max_position_error_m, err);
    for (int i = 0; i < 3; ++i) M.peak_gimbal_deg[i] = std::max(M.peak_gimbal_deg[i], rad2deg(std::abs(t.gimbal_rad(i))));
    M.min_fuel_kg = std::min(M.min_fuel_kg, t.fuel_kg);
    if (tilt > S.max_tilt_rad) fail("tilt above " + std::to_string(rad2deg(S.max_tilt_rad)) + " deg", t.t_s);
    if (t.omega_body_rad_s.norm() > S.max_body_rate_rad_s) fail("body rate above the threshold", t.t_s);
    if (err > S.max_position_error_m) fail("position error above " + std::to_string(S.max_position_error_m) + " m", t.t_s);
    record(t, ctrl_mass);
  };
  observe(plant.truth(), fs.mass_kg);

  const int n_steps = static_cast<int>(std::llround(T_end / Ts));
  bool aborted = false;
  fsw.start_mission(0.0);
  size_t mission_seen = 0;  // samples the flight software has read
  if (config.keep_sensors) {
    res.engine_on_times_s.push_back(0.0);
    res.engine_on_states.push_back(true);
  }
  for (int k = 0; k < n_steps && !aborted; ++k) {
    const double t_k = k * Ts;
    if (config.stop && config.stop())
      throw ClosedLoopStopped("flight stopped by the caller at t = " + std::to_string(t_k) + " s");
    if (config.keep_sensors) res.sensors.insert(res.sensors.end(), samples.begin(), samples.end());
    samples.clear();
    mission_seen = 0;
    // The control instant: estimator, mission, observer, controller, backlash inverse.
    const ControlReport& rep = fsw.control(t_k);
    if (rep.nmpc_stepped) {
      res.qp_iterations.push_back(rep.qp_iterations);
      res.sqp_iterations.push_back(rep.sqp_iterations);
      if (!rep.optimized) ++M.controller_failures;
    }
    const double solve_s = rep.controller_time_s;
    res.solve_time_s.push_back(solve_s);
    if (rep.non_finite) fail("controller returned a non-finite command", t_k);
    if (config.keep_sensors) res.controller_commands.push_back(rep.controller_command);
    const double delay = std::min(0.999 * Ts, config.measured_delay ? solve_s : config.compute_delay_s);
    // Advance the plant: the old command until the delay has passed, then the new one.
    const double t_switch = t_k + delay;
    fsw.send(t_switch);
    const double t_next = (k + 1) * Ts;
    double t = t_k;
    while (t < t_next - 1e-12) {
      double t_to = std::min(t_next, std::floor((t + 1e-9) / config.record_dt_s + 1) * config.record_dt_s);
      if (t < t_switch - 1e-12 && t_to > t_switch) t_to = t_switch;
      const double t_prev = plant.time_s();
      const bool engine_on = fsw.engine_on();
      // The plant's own clock (t_k can differ from it in the last bit): the fuel and throttle ramp run on it.
      const Input u = fsw.actuate(t_prev);
      const IntegratorStatus st = plant.step(t_to, PlantCommand{u, engine_on}, samples);
      fsw.sense(plant.time_s(), samples.data() + mission_seen, samples.size() - mission_seen);
      mission_seen = samples.size();
      if (config.keep_sensors && fsw.engine_on() != engine_on) {
        res.engine_on_times_s.push_back(plant.time_s());
        res.engine_on_states.push_back(fsw.engine_on());
      }
      if (st != IntegratorStatus::ok) {
        fail(std::string("plant integration failed: ") + to_string(st), t);
        aborted = true;
        break;
      }
      t = plant.time_s();
      if (t >= t_switch - 1e-12 && config.keep_sensors &&
          (res.commands.empty() || res.commands.back() != fs.pending)) {
        res.command_times_s.push_back(std::max(t_switch, t_prev));
        res.commands.push_back(fs.pending);
      }
      const double rec_pos = t / config.record_dt_s;
      if (std::abs(rec_pos - std::round(rec_pos)) < 1e-6) {
        const PlantTruth tr = plant.truth();
        observe(tr, fs.mass_kg);
        if (!std::isfinite(tr.position_ned_m.norm()) ||
            (tr.position_ned_m - fs.tracked).norm() > config.abort_position_error_m) {
          fail("diverged", t);
          aborted = true;
          break;
        }
      }
    }
  }

  if (config.keep_sensors) res.sensors.insert(res.sensors.end(), samples.begin(), samples.end());
  const PlantTruth end = plant.truth();
  M.t_end_s = end.t_s;
  const Vec3 ref_end = scenario.reference.position(end.t_s);
  M.landing_error_xy_m = (end.position_ned_m.head<2>() - ref_end.head<2>()).norm();
  M.fuel_used_kg = vehicle.fuel_initial_kg - end.fuel_kg;
  M.fuel_used_fraction = vehicle.fuel_initial_kg > 0 ? M.fuel_used_kg / vehicle.fuel_initial_kg : 0;
  M.rms_position_error_m = end.t_s > 0 ? std::sqrt(rms_acc / end.t_s) : 0;
  M.touchdown_speed_m_s = plant.contact().touchdown_vertical_speed_m_s;
  if (mission) {
    const ContactRecord& c = plant.contact();
    const MissionSummary ms = fsw.mission_summary();
    const Vec3& target = ms.target;
    M.rest_error_xy_m = (end.position_ned_m.head<2>() - target.head<2>()).norm();
    M.landing_error_xy_m = M.rest_error_xy_m;  // eq. 18 at t_end: the vehicle at rest on the pad
    if (c.has_first_touchdown) {
      const PlantTruth& td = c.first_touchdown;
      M.touched_down = true;
      M.touchdown_time_s = td.t_s;
      M.touchdown_n_m = td.position_ned_m(0);
      M.touchdown_e_m = td.position_ned_m(1);
      M.touchdown_error_xy_m = (td.position_ned_m.head<2>() - target.head<2>()).norm();
      M.touchdown_v_down_m_s = td.velocity_ned_m_s(2);
      M.touchdown_v_horizontal_m_s = td.velocity_ned_m_s.head<2>().norm();
      M.touchdown_tilt_deg = rad2deg(tilt_from_vertical(td.q_body_to_ned));
      M.touchdown_body_rate_deg_s = rad2deg(td.omega_body_rad_s.norm());
      M.fuel_to_touchdown_kg = vehicle.fuel_initial_kg - td.fuel_kg;
      if (ms.touchdown_detected_s >= 0) M.detection_delay_s = ms.touchdown_detected_s - td.t_s;
    }
    if (cut_seen) {
      M.engines_off_time_s = t_cut;
      M.fuel_to_engines_off_kg = fuel_at_cut;
      M.fuel_excess_over_hover_kg = fuel_at_cut - hover_fuel;
      M.max_body_rate_after_cut_deg_s = max_rate_after_cut;
    }
    M.final_phase = ms.phase;
    M.abort_reason = ms.abort_reason;
    res.mission_events = ms.events;
  }
  M.final_vertical_speed_m_s = end.velocity_ned_m_s(2);
  if (M.touchdown_speed_m_s > S.touchdown_max_vertical_speed_m_s) fail("touchdown too fast", end.t_s);
  if (plant.contact().tipped_over) fail("tipped over on the ground", end.t_s);
  if (aborted && M.stable) fail("run aborted", end.t_s);
  std::vector<double> qp(res.qp_iterations.begin(), res.qp_iterations.end());
  std::vector<double> sqp(res.sqp_iterations.begin(), res.sqp_iterations.end());
  M.qp_iterations_median = percentile(qp, 0.5);
  M.qp_iterations_p99 = percentile(qp, 0.99);
  M.sqp_iterations_median = percentile(sqp, 0.5);
  M.sqp_iterations_p99 = percentile(sqp, 0.99);
  M.solve_time_median_s = percentile(res.solve_time_s, 0.5);
  M.solve_time_p99_s = percentile(res.solve_time_s, 0.99);
  return res;
}

}  // namespace

FlightSoftwareConfig flight_software_config(const ClosedLoopConfig& config, bool flight_test) {
  FlightSoftwareConfig fc;
  fc.controller = config.controller;
  fc.nmpc_method = config.nmpc_method;
  fc.flight_test = flight_test;
  fc.disturbance_observer = config.disturbance_observer;
  // A wall-time cap makes results depend on the machine's load: only the
  // measured-delay mode (non-deterministic by design) keeps it.
  fc.nmpc_max_solve_time_s = config.measured_delay ? NmpcSettings{}.max_solve_time_s : 0.0;
  fc.nmpc_prediction_backlash = config.nmpc_prediction_backlash;
  fc.nmpc_prediction_backlash_smoothing = config.nmpc_prediction_backlash_smoothing;
  fc.gimbal_excitation_rad = config.gimbal_excitation_rad;
  fc.gimbal_excitation_start_s = config.gimbal_excitation_start_s;
  return fc;
}

ClosedLoopResult run_closed_loop(const VehicleParams& vehicle, const ControllerParams& controller_given,
                                 const ScenarioParams& scenario, const ClosedLoopConfig& config, std::uint64_t seed) {
  const ControllerParams controller = controller_for_config(controller_given, config);  // vtvl/scenario_case.hpp
  check_config(config);
  const std::string mode = landing_mode_of(scenario, config);
  const bool flight_test = mode == "flight_test";
  const PlantConfig pc = plant_config_for(scenario, config, flight_test, seed);
  Plant plant(vehicle, scenario, pc, seed);

  // The flight software (vtvl/flight_software.hpp): estimator, mission
  // manager and flight plan, observer, controller, backlash inverse.
  FlightSoftware fsw;
  fsw.setup(vehicle, controller, scenario, flight_software_config(config, flight_test),
            config.estimator == "ekf" ? nullptr : make_truth_estimator(plant));
  const std::unique_ptr<FlightSoftwareLink> link = make_local_link(fsw);
  return fly(vehicle, scenario, config, mode, pc, plant, *link);
}

ClosedLoopResult run_closed_loop_linked(const VehicleParams& vehicle, const ScenarioParams& scenario,
                                        const ClosedLoopConfig& config, std::uint64_t seed, FlightSoftwareLink& fsw) {
  check_config(config);
  const std::string mode = landing_mode_of(scenario, config);
  const bool flight_test = mode == "flight_test";
  if (fsw.flight_test() != flight_test)
    throw InputError("", "landing_mode", std::string("the flight software flies ") +
                                             (fsw.flight_test() ? "flight_test" : "paper_compat") + ", the plant " + mode);
  const PlantConfig pc = plant_config_for(scenario, config, flight_test, seed);
  Plant plant(vehicle, scenario, pc, seed);
  return fly(vehicle, scenario, config, mode, pc, plant, fsw);
}

std::vector<ClosedLoopResult> run_closed_loop_batch(const VehicleParams& vehicle, const ControllerParams& controller,
                                                    const ScenarioParams& scenario, const ClosedLoopConfig& config,
                                                    const std::vector<std::uint64_t>& seeds, int threads,
                                                    bool keep_trajectories) {
  std::vector<ClosedLoopResult> out(seeds.size());
  std::vector<std::string> errors(seeds.size());
  const int n = threads > 0 ? threads : std::max(1u, std::thread::hardware_concurrency());
  std::atomic<size_t> next{0};
  auto worker = [&]() {
    for (size_t i = next++; i < seeds.size(); i = next++) {
      try {
        out[i] = run_closed_loop(vehicle, controller, scenario, config, seeds[i]);
        if (!keep_trajectories) {
          out[i].trajectory.clear();
          out[i].trajectory.shrink_to_fit();
        }
      } catch (const std::exception& e) {
        errors[i] = e.what();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int i = 0; i < std::min<int>(n, static_cast<int>(seeds.size())); ++i) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  for (size_t i = 0; i < seeds.size(); ++i)
    if (!errors[i].empty()) throw std::runtime_error("seed " + std::to_string(seeds[i]) + ": " + errors[i]);
  return out;
}

}  // namespace vtvl
