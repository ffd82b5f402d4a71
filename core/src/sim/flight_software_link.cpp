// The in-process flight-software link (vtvl/flight_software_link.hpp): the
// closed loop's calls passed straight to a FlightSoftware.
#include "vtvl/flight_software_link.hpp"

#include "vtvl/mission.hpp"
#include "vtvl/nmpc.hpp"

namespace vtvl {

void flight_software_status(const FlightSoftware& fsw, double t_s, FlightSoftwareStatus& s) {
  s.t_s = t_s;
  s.estimate = fsw.estimate();
  s.mass_kg = fsw.mass_kg();
  s.applied = fsw.applied_command(t_s);
  s.applied_throttle = fsw.mission_throttle(t_s, s.applied(iu::throttle));
  s.pending = fsw.with_mission_throttle(t_s, fsw.pending_command());
  s.tracked = fsw.tracked_position(t_s);
  s.phase = fsw.mission() ? static_cast<int>(fsw.mission()->phase()) : -1;
  s.engine_on = fsw.engine_on();
}

namespace {

class LocalLink : public FlightSoftwareLink {
 public:
  explicit LocalLink(FlightSoftware& f) : fsw_(f) {}
  bool flight_test() const override { return fsw_.mission() != nullptr; }
  void reset(const State& x0, const Input& u0) override {
    fsw_.reset(x0, u0);
    flight_software_status(fsw_, 0.0, status_);
  }
  void start_mission(double t_s) override { fsw_.start_mission(t_s); }
  const ControlReport& control(double t_k) override {
    fsw_.control(t_k);
    report_.t_s = t_k;
    report_.nmpc_stepped = fsw_.nmpc_stepped();
    if (report_.nmpc_stepped) {
      const NmpcInfo& info = fsw_.nmpc()->info();
      report_.qp_iterations = info.qp_iterations;
      report_.sqp_iterations = info.sqp_iterations;
      report_.optimized = is_optimized(info.status);
    }
    report_.controller_time_s = fsw_.controller_time_s();
    report_.non_finite = fsw_.command_non_finite();
    report_.controller_command = fsw_.controller_command();
    return report_;
  }
  void send(double t_apply_s) override { fsw_.send(t_apply_s); }
  bool engine_on() const override { return fsw_.engine_on(); }
  const Input& actuate(double t_s) override { return fsw_.actuate(t_s); }
  void sense(double t_s, const SensorSample* samples, std::size_t n) override {
    fsw_.sense(t_s, samples, n);
    flight_software_status(fsw_, t_s, status_);
  }
  const FlightSoftwareStatus& status() const override { return status_; }
  MissionSummary mission_summary() const override {
    MissionSummary m;
    const MissionManager* mission = fsw_.mission();
    if (!mission) return m;
    m.target = fsw_.plan()->target();
    m.touchdown_detected_s = mission->touchdown_detected_s();
    m.phase = to_string(mission->phase());
    m.abort_reason = mission->abort_reason();
    for (const auto& e : mission->events()) m.events.emplace_back(e.first, to_string(e.second));
    return m;
  }

 private:
  FlightSoftware& fsw_;
  FlightSoftwareStatus status_;
  ControlReport report_;
};

}  // namespace

std::unique_ptr<FlightSoftwareLink> make_local_link(FlightSoftware& fsw) { return std::make_unique<LocalLink>(fsw); }

}  // namespace vtvl
