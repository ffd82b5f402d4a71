// The plant's side of software in the loop over LCM (core/sil/plant_link.hpp).
#include "sil/plant_link.hpp"

#include <lcm/lcm.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>
#include <unistd.h>

#include "vtvl/mission.hpp"
#include "vtvl_sil_altimeter_t.h"
#include "vtvl_sil_attitude_t.h"
#include "vtvl_sil_command_t.h"
#include "vtvl_sil_fsw_status_t.h"
#include "vtvl_sil_gimbal_encoder_t.h"
#include "vtvl_sil_imu_t.h"
#include "vtvl_sil_init_t.h"
#include "vtvl_sil_leg_switches_t.h"
#include "vtvl_sil_load_cell_t.h"
#include "vtvl_sil_meta_t.h"
#include "vtvl_sil_position_t.h"
#include "vtvl_sil_tick_t.h"

namespace vtvl::sil {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

class LcmPlantLink : public PlantLink {
 public:
  explicit LcmPlantLink(const PlantLinkOptions& o) : opt_(o) {
    lcm_ = lcm_create(o.lcm_url.c_str());
    if (!lcm_) throw std::runtime_error("LCM: cannot open " + o.lcm_url);
    // A session id no earlier flight on this URL used: the flight software answers one flight only.
    session_ = static_cast<int64_t>(std::chrono::system_clock::now().time_since_epoch().count()) ^
               (static_cast<int64_t>(getpid()) << 40);
    vtvl_sil_fsw_status_t_subscribe(lcm_, "VTVL_SIL_STATUS", &LcmPlantLink::on_status, this);
    vtvl_sil_command_t_subscribe(lcm_, "VTVL_SIL_COMMAND", &LcmPlantLink::on_command, this);
  }
  ~LcmPlantLink() override {
    try {
      finish();
    } catch (...) {
    }
    lcm_destroy(lcm_);
  }

  bool flight_test() const override { return opt_.flight_test; }

  void reset(const State& x0, const Input& u0) override {
    vtvl_sil_init_t m{};
    m.session = session_;
    for (int i = 0; i < kNx; ++i) m.x0[i] = x0(i);
    for (int i = 0; i < kNu; ++i) m.u0[i] = u0(i);
    m.control_period_s = opt_.control_period_s;
    m.n_control_steps = opt_.n_control_steps;
    m.compute_delay_s = opt_.compute_delay_s;
    m.lockstep = opt_.lockstep ? 1 : 0;
    publish_meta();
    // Repeated until the flight software answers (it may subscribe after the first one).
    const auto t0 = Clock::now();
    while (command_seq_ < 0) {
      vtvl_sil_init_t_publish(lcm_, "VTVL_SIL_INIT", &m);
      const auto t_send = Clock::now();
      while (command_seq_ < 0 && seconds_since(t_send) < 0.25) lcm_handle_timeout(lcm_, 50);
      if (command_seq_ < 0 && seconds_since(t0) > opt_.startup_timeout_s)
        throw FlightSoftwareLost("no flight software answered on " + opt_.lcm_url + " within " +
                                     std::to_string(opt_.startup_timeout_s) + " s (is `vtvl fsw` running?)",
                                 0.0);
    }
    take_reply(0, 0.0);
    status_.phase = opt_.flight_test ? static_cast<int>(MissionPhase::pad) : -1;  // before start_mission
    wall0_ = Clock::now();
    last_command_wall_ = wall0_;
  }

  void start_mission(double) override {}  // the flight software's reset took off

  const ControlReport& control(double t_k) override {
    if (opt_.lockstep && last_status_.control_seq != n_control_)
      throw std::runtime_error("software in the loop: the flight software did not run control instant " +
                               std::to_string(n_control_) + " at t = " + std::to_string(t_k) + " s");
    ++n_control_;
    return report_;
  }
  void send(double) override {}  // the flight software applies its command from t_k + the compute delay
  bool engine_on() const override { return engine_on_; }
  const Input& actuate(double) override { return u_; }

  void sense(double t_s, const SensorSample* samples, std::size_t n) override {
    const bool control_tick = t_s >= static_cast<double>(n_control_) * opt_.control_period_s - 1e-12 &&
                              n_control_ < opt_.n_control_steps;
    if (!opt_.lockstep) {  // pace: sample instant t_s is wall time t_s after the start
      const double behind = seconds_since(wall0_) - t_s;
      if (behind < 0) std::this_thread::sleep_for(std::chrono::duration<double>(-behind));
      timing_.max_behind_s = std::max(timing_.max_behind_s, behind);
    }
    for (std::size_t i = 0; i < n; ++i) publish_sample(samples[i]);
    vtvl_sil_tick_t tick{};
    tick.session = session_;
    tick.seq = ++seq_;
    tick.t_s = t_s;
    tick.n_samples = static_cast<int32_t>(n);
    tick.done = 0;
    vtvl_sil_tick_t_publish(lcm_, "VTVL_SIL_TICK", &tick);
    if (opt_.lockstep) {
      wait_for(seq_, t_s);
      take_reply(seq_, t_s);
      return;
    }
    if (control_tick) {
      if (awaiting_control_ >= 0) ++timing_.deadline_misses;  // the last one not answered before this one
      awaiting_control_ = n_control_;
      control_wall_ = Clock::now();
      ++timing_.control_instants;
    }
    while (lcm_handle_timeout(lcm_, 0) > 0) {
    }
    if (seconds_since(last_command_wall_) > opt_.command_timeout_s)
      throw FlightSoftwareLost(lost_text(t_s), t_s);
    if (command_seq_ > 0 || status_seq_ > 0) take_reply(-1, t_s);
  }

  const FlightSoftwareStatus& status() const override { return status_; }

  MissionSummary mission_summary() const override {
    MissionSummary m;
    const vtvl_sil_fsw_status_t& s = last_status_;
    for (int i = 0; i < 3; ++i) m.target(i) = s.plan_target_ned_m[i];
    m.touchdown_detected_s = s.touchdown_detected_s;
    m.phase = to_string(static_cast<MissionPhase>(s.phase));
    m.abort_reason = abort_reason_;
    for (const auto& e : events_) m.events.emplace_back(e.first, to_string(static_cast<MissionPhase>(e.second)));
    return m;
  }

  const LinkTiming& timing() const override { return timing_; }

  void finish() override {
    if (finished_) return;
    finished_ = true;
    if (!opt_.lockstep && awaiting_control_ >= 0) {  // the last control instant's answer
      const auto t0 = Clock::now();
      while (awaiting_control_ >= 0 && seconds_since(t0) < opt_.control_period_s) lcm_handle_timeout(lcm_, 10);
      if (awaiting_control_ >= 0) ++timing_.deadline_misses;
    }
    publish_meta();
    vtvl_sil_tick_t tick{};
    tick.session = session_;
    tick.seq = seq_ + 1;
    tick.done = 1;
    for (int i = 0; i < 3; ++i) vtvl_sil_tick_t_publish(lcm_, "VTVL_SIL_TICK", &tick);
  }

 private:
  std::string lost_text(double t_s) const {
    return "flight software lost: no command within " + std::to_string(opt_.command_timeout_s) +
           " s of wall time at t = " + std::to_string(t_s) + " s (the flight is aborted)";
  }

  void wait_for(int64_t seq, double t_s) {
    const auto t0 = Clock::now();
    while (command_seq_ < seq) {
      const double left = opt_.command_timeout_s - seconds_since(t0);
      if (left <= 0) throw FlightSoftwareLost(lost_text(t_s), t_s);
      lcm_handle_timeout(lcm_, std::max(1, static_cast<int>(std::ceil(left * 1000))));
    }
  }

  // The reply of tick `seq` (-1: the latest) into the status, control report and command.
  void take_reply(int64_t seq, double t_s) {
    if (seq >= 0 && (status_seq_ != seq || command_seq_ != seq))
      throw std::runtime_error("software in the loop: tick " + std::to_string(seq) + " at t = " + std::to_string(t_s) +
                               " s answered out of order (status " + std::to_string(status_seq_) + ", command " +
                               std::to_string(command_seq_) + ")");
    const vtvl_sil_fsw_status_t& s = last_status_;
    if ((s.flight_test != 0) != opt_.flight_test)
      throw std::runtime_error(std::string("software in the loop: the flight software flies ") +
                               (s.flight_test ? "flight_test" : "paper_compat") + ", the plant " +
                               (opt_.flight_test ? "flight_test" : "paper_compat") +
                               " (the scenario's landing.mode on both sides)");
    status_.t_s = s.t_s;
    for (int i = 0; i < kNx; ++i) status_.estimate(i) = s.x_est[i];
    status_.mass_kg = s.mass_kg;
    for (int i = 0; i < kNu; ++i) {
      status_.applied(i) = s.u_applied[i];
      status_.pending(i) = s.u_pending[i];
    }
    status_.applied_throttle = s.throttle_applied;
    for (int i = 0; i < 3; ++i) status_.tracked(i) = s.plan_position_ned_m[i];
    status_.phase = opt_.flight_test ? static_cast<int>(s.phase) : -1;
    status_.engine_on = s.engine_on != 0;
  }

  void publish_meta() {
    if (opt_.meta_json.empty()) return;
    vtvl_sil_meta_t m{};
    m.session = session_;
    m.json = const_cast<char*>(opt_.meta_json.c_str());
    vtvl_sil_meta_t_publish(lcm_, "VTVL_SIL_META", &m);
  }

  void publish_sample(const SensorSample& s) {
    switch (s.kind) {
      case SensorKind::imu: {
        vtvl_sil_imu_t m{};
        m.session = session_;
        m.t_s = s.t_s;
        for (int i = 0; i < 3; ++i) {
          m.gyro_rad_s[i] = s.v[i];
          m.accel_m_s2[i] = s.v[3 + i];
        }
        vtvl_sil_imu_t_publish(lcm_, "VTVL_SIL_IMU", &m);
        break;
      }
      case SensorKind::attitude: {
        vtvl_sil_attitude_t m{};
        m.session = session_;
        m.t_s = s.t_s;
        for (int i = 0; i < 4; ++i) m.q_body_to_ned[i] = s.v[i];
        vtvl_sil_attitude_t_publish(lcm_, "VTVL_SIL_ATTITUDE", &m);
        break;
      }
      case SensorKind::position: {
        vtvl_sil_position_t m{};
        m.session = session_;
        m.t_s = s.t_s;
        for (int i = 0; i < 3; ++i) {
          m.position_ned_m[i] = s.v[i];
          m.velocity_ned_m_s[i] = s.v[3 + i];
        }
        vtvl_sil_position_t_publish(lcm_, "VTVL_SIL_POSVEL", &m);
        break;
      }
      case SensorKind::encoder: {
        vtvl_sil_gimbal_encoder_t m{};
        m.session = session_;
        m.t_s = s.t_s;
        for (int i = 0; i < 3; ++i) m.gimbal_rad[i] = s.v[i];
        vtvl_sil_gimbal_encoder_t_publish(lcm_, "VTVL_SIL_ENCODER", &m);
        break;
      }
      case SensorKind::load_cell: {
        vtvl_sil_load_cell_t m{};
        m.session = session_;
        m.t_s = s.t_s;
        m.thrust_N = s.v[0];
        vtvl_sil_load_cell_t_publish(lcm_, "VTVL_SIL_LOAD_CELL", &m);
        break;
      }
      case SensorKind::altimeter: {
        vtvl_sil_altimeter_t m{};
        m.session = session_;
        m.t_s = s.t_s;
        m.height_m = s.v[0];
        m.valid = s.v[1];
        vtvl_sil_altimeter_t_publish(lcm_, "VTVL_SIL_ALTIMETER", &m);
        break;
      }
      case SensorKind::leg_contact: {
        vtvl_sil_leg_switches_t m{};
        m.session = session_;
        m.t_s = s.t_s;
        m.any_closed = s.v[0] != 0 ? 1 : 0;
        m.closed_mask = static_cast<int32_t>(s.v[1]);
        vtvl_sil_leg_switches_t_publish(lcm_, "VTVL_SIL_LEGS", &m);
        break;
      }
    }
  }

  static void on_status(const lcm_recv_buf_t*, const char*, const vtvl_sil_fsw_status_t* m, void* user) {
    auto* self = static_cast<LcmPlantLink*>(user);
    if (m->session != self->session_ || m->seq <= self->status_seq_) return;
    self->status_seq_ = m->seq;
    vtvl_sil_fsw_status_t& s = self->last_status_;
    std::memcpy(&s, m, sizeof(s));
    s.event_t_s = nullptr;  // the arrays and string live in the message only: copied below
    s.event_phase = nullptr;
    s.abort_reason = nullptr;
    self->abort_reason_ = m->abort_reason ? m->abort_reason : "";
    self->events_.clear();
    for (int i = 0; i < m->n_events; ++i) self->events_.emplace_back(m->event_t_s[i], m->event_phase[i]);
    if (m->control_seq >= 0) {
      ControlReport& r = self->report_;
      r.t_s = m->control_t_s;
      r.nmpc_stepped = m->nmpc_stepped != 0;
      if (r.nmpc_stepped) {
        r.qp_iterations = m->qp_iterations;
        r.sqp_iterations = m->sqp_iterations;
        r.optimized = m->optimized != 0;
      }
      r.controller_time_s = m->controller_time_s;
      r.non_finite = m->non_finite != 0;
      for (int i = 0; i < kNu; ++i) r.controller_command(i) = m->u_controller[i];
      if (!self->opt_.lockstep && m->control_seq == self->awaiting_control_) {
        self->timing_.command_latency_s.push_back(seconds_since(self->control_wall_));
        self->awaiting_control_ = -1;
      }
    }
  }

  static void on_command(const lcm_recv_buf_t*, const char*, const vtvl_sil_command_t* m, void* user) {
    auto* self = static_cast<LcmPlantLink*>(user);
    if (m->session != self->session_ || m->seq <= self->command_seq_) return;
    self->command_seq_ = m->seq;
    for (int i = 0; i < 3; ++i) self->u_(iu::gimbal + i) = m->gimbal_rad[i];
    self->u_(iu::throttle) = m->throttle;
    self->engine_on_ = m->engine_on != 0;
    self->last_command_wall_ = Clock::now();
  }

  PlantLinkOptions opt_;
  lcm_t* lcm_ = nullptr;
  int64_t session_ = 0;
  int64_t seq_ = 0;
  int64_t status_seq_ = -1, command_seq_ = -1;
  int n_control_ = 0;
  vtvl_sil_fsw_status_t last_status_{};
  std::string abort_reason_;
  std::vector<std::pair<double, int>> events_;
  FlightSoftwareStatus status_;
  ControlReport report_;
  Input u_ = Input::Zero();
  bool engine_on_ = true;
  bool finished_ = false;
  LinkTiming timing_;
  int awaiting_control_ = -1;
  Clock::time_point wall0_, control_wall_, last_command_wall_;
};

}  // namespace

std::unique_ptr<PlantLink> make_plant_link(const PlantLinkOptions& options) {
  return std::make_unique<LcmPlantLink>(options);
}

}  // namespace vtvl::sil
