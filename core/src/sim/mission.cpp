// The flight plan and the mission manager of vtvl/mission.hpp.
#include "vtvl/mission.hpp"

#include <algorithm>
#include <cmath>

#include "vtvl/errors.hpp"
#include "vtvl/quaternion.hpp"

namespace vtvl {

namespace {

// Minimum-jerk blend s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivative.
double min_jerk(double tau) { return tau * tau * tau * (10 - 15 * tau + 6 * tau * tau); }
double min_jerk_rate(double tau) { return 30 * tau * tau * (1 - 2 * tau + tau * tau); }

constexpr double kPeakSpeedFactor = 1.875;     // max s'(tau)
constexpr double kPeakAccelFactor = 5.7735027;  // max |s''(tau)| = 10 / sqrt(3)

struct Leg {
  double t0, t1;
  Vec3 a, b;
};

}  // namespace

FlightPlan::FlightPlan(const Reference& ref, const FlightPlanLimits& lim, double terminal_descent_height_m,
                       double max_depth_below_target_m, double duration_s, double takeoff_hover_height_m,
                       double takeoff_hover_s)
    : lim_(lim), depth_(max_depth_below_target_m) {
  const std::vector<Waypoint>& w = ref.waypoints;
  if (w.size() < 2) throw InputError("", "reference.waypoints", "a flight-test plan needs at least two waypoints");
  if (!(lim.max_speed_m_s > 0) || !(lim.max_acceleration_m_s2 > 0) || !(lim.touchdown_speed_m_s > 0) ||
      lim.touchdown_speed_m_s > lim.max_speed_m_s)
    throw InputError("", "landing", "flight-test limits must be positive with the touchdown speed within the speed limit");
  t_end_ = duration_s + 5.0;
  target_ = w.back().position_ned_m;
  // The legs before the approach: minimum-jerk moves on the schedule where it allows.
  std::vector<Leg> legs;
  double t_cur = w.front().t_s;
  legs.push_back({0.0, t_cur, w.front().position_ned_m, w.front().position_ned_m});
  Vec3 from = w.front().position_ned_m;  // where the next leg starts
  if (takeoff_hover_height_m > 0) {
    const Vec3 hover = from - takeoff_hover_height_m * Vec3::UnitZ();
    const double h = takeoff_hover_height_m;
    const double T = std::max(kPeakSpeedFactor * h / lim.max_speed_m_s, std::sqrt(kPeakAccelFactor * h / lim.max_acceleration_m_s2));
    legs.push_back({t_cur, t_cur + T, from, hover});
    legs.push_back({t_cur + T, t_cur + T + takeoff_hover_s, hover, hover});
    t_cur += T + takeoff_hover_s;
    from = hover;
  }
  for (size_t i = 1; i + 1 < w.size(); ++i) {
    const Vec3 a = from, b = w[i].position_ned_m;
    from = b;
    const double D = (b - a).norm();
    const double start = std::max(t_cur, w[i - 1].t_s);
    if (start > t_cur) legs.push_back({t_cur, start, a, a});
    double T = w[i].t_s - start;
    if (D > 0) T = std::max({T, kPeakSpeedFactor * D / lim.max_speed_m_s, std::sqrt(kPeakAccelFactor * D / lim.max_acceleration_m_s2)});
    T = std::max(T, 0.0);
    legs.push_back({start, start + T, a, b});
    t_cur = start + T;
  }
  // The approach: accelerate, cruise, blend to the touchdown speed, keep it past the target.
  const Vec3 a = from, b = target_;
  const double start = std::max(t_cur, w[w.size() - 2].t_s);
  if (start > t_cur) legs.push_back({t_cur, start, a, a});
  const double D = (b - a).norm();
  const Vec3 dir = D > 1e-9 ? Vec3((b - a) / D) : Vec3::UnitZ();
  const double T_sched = w.back().t_s - start;
  const double v_c = std::clamp(T_sched > 0 ? D / T_sched : lim.max_speed_m_s, lim.touchdown_speed_m_s, lim.max_speed_m_s);
  const double h = std::max(terminal_descent_height_m, 1e-6);
  const long n = static_cast<long>(std::ceil(t_end_ / kDt)) + 1;
  p_.resize(n);
  v_.resize(n);
  size_t leg = 0;
  double s = 0, speed = 0;
  bool approach = false;
  t_terminal_ = t_arrival_ = -1;
  for (long k = 0; k < n; ++k) {
    const double t = k * kDt;
    while (leg < legs.size() && t > legs[leg].t1 + 1e-12) ++leg;
    if (leg < legs.size() && !approach) {
      const Leg& L = legs[leg];
      const double T = L.t1 - L.t0;
      const double tau = T > 0 ? std::clamp((t - L.t0) / T, 0.0, 1.0) : 1.0;
      p_[k] = L.a + min_jerk(tau) * (L.b - L.a);
      v_[k] = T > 0 ? Vec3(min_jerk_rate(tau) / T * (L.b - L.a)) : Vec3::Zero();
      continue;
    }
    approach = true;
    // Speed wanted at the distance flown; the change limited by the acceleration limit.
    const double r = D - s;
    double want = v_c;
    if (r < h) want = r > 0 ? lim.touchdown_speed_m_s + (v_c - lim.touchdown_speed_m_s) * r / h : lim.touchdown_speed_m_s;
    // stop at max depth below the target, braking at the acceleration limit
    want = std::min(want, std::sqrt(2 * lim.max_acceleration_m_s2 * std::max(0.0, D + depth_ - s)));
    if (r < h && t_terminal_ < 0) t_terminal_ = t;
    if (r <= 0 && t_arrival_ < 0) t_arrival_ = t;
    const double dv = lim.max_acceleration_m_s2 * kDt;
    const double next = std::clamp(want, speed - dv, speed + dv);
    p_[k] = a + s * dir;
    v_[k] = speed * dir;
    s = std::min(s + 0.5 * (speed + next) * kDt, D + depth_);
    speed = s >= D + depth_ - 1e-12 ? 0.0 : next;
  }
  if (t_terminal_ < 0) t_terminal_ = t_end_;
  if (t_arrival_ < 0) t_arrival_ = t_end_;
}

Vec3 FlightPlan::position(double t) const {
  if (p_.empty()) return Vec3::Zero();
  const double x = std::max(0.0, t) / kDt;
  const long k = static_cast<long>(std::floor(x));
  if (k + 1 >= static_cast<long>(p_.size())) return p_.back();
  const double f = x - static_cast<double>(k);
  return (1 - f) * p_[k] + f * p_[k + 1];
}

Vec3 FlightPlan::velocity(double t) const {
  if (v_.empty()) return Vec3::Zero();
  const double x = std::max(0.0, t) / kDt;
  const long k = static_cast<long>(std::floor(x));
  if (k + 1 >= static_cast<long>(v_.size())) return Vec3::Zero();
  const double f = x - static_cast<double>(k);
  return (1 - f) * v_[k] + f * v_[k + 1];
}

void FlightPlan::land_here(double t_s, const Vec3& p) {
  const long k0 = std::clamp<long>(static_cast<long>(std::ceil(t_s / kDt)), 0, static_cast<long>(p_.size()));
  const double z_stop = target_(2) + depth_;
  double z = p(2), speed = 0;
  for (size_t k = static_cast<size_t>(k0); k < p_.size(); ++k) {
    p_[k] = Vec3(p(0), p(1), z);
    v_[k] = Vec3(0, 0, speed);
    const double next = z >= z_stop ? 0.0 : std::min(lim_.touchdown_speed_m_s, speed + lim_.max_acceleration_m_s2 * kDt);
    z = std::min(z + 0.5 * (speed + next) * kDt, std::max(z, z_stop));
    speed = next;
  }
  t_terminal_ = std::min(t_terminal_, t_s);
}

void FlightPlan::hold(double t_s, const Vec3& p) {
  const long k0 = std::clamp<long>(static_cast<long>(std::ceil(t_s / kDt)), 0, static_cast<long>(p_.size()));
  for (size_t k = static_cast<size_t>(k0); k < p_.size(); ++k) {
    p_[k] = p;
    v_[k].setZero();
  }
}

const char* to_string(MissionPhase p) {
  switch (p) {
    case MissionPhase::pad: return "pad";
    case MissionPhase::takeoff: return "take-off";
    case MissionPhase::flight: return "flight";
    case MissionPhase::terminal_descent: return "terminal descent";
    case MissionPhase::touchdown: return "touchdown";
    case MissionPhase::engines_off: return "engines off";
    case MissionPhase::landed: return "landed";
    case MissionPhase::abort: return "abort";
  }
  return "?";
}

MissionManager::MissionManager(const MissionParams& params, const SensorParams& sensors) : p_(params), s_(sensors) {
  reset();
  events_.reserve(32);  // every phase a few times over: entering a phase allocates nothing
}

void MissionManager::reset() {
  phase_ = MissionPhase::pad;
  engine_on_ = true;
  idle_ = false;
  legs_closed_ = 0;
  altimeter_m_ = 1e9;
  altimeter_valid_ = false;
  cond_since_ = calm_since_ = stall_since_ = -1;
  v_down_est_ = 0;
  t_touchdown_ = t_engines_off_ = t_idle_ = -1;
  aborted_ = false;
  abort_reason_.clear();
  events_.clear();
}

void MissionManager::enter(MissionPhase p, double t_s) {
  phase_ = p;
  cond_since_ = stall_since_ = -1;
  events_.emplace_back(t_s, p);
}

void MissionManager::start(double t_s) { enter(MissionPhase::takeoff, t_s); }

double MissionManager::throttle_fraction(double t) const {
  if (!idle_) return 1.0;
  if (!engine_on_ || p_.throttle_ramp_s <= 0) return 0.0;
  return std::clamp(1.0 - (t - t_idle_) / p_.throttle_ramp_s, 0.0, 1.0);
}

bool MissionManager::controller_active() const {
  return engine_on_ && !idle_ && phase_ != MissionPhase::pad;
}

void MissionManager::on_samples(const std::vector<SensorSample>& samples, size_t from) {
  for (size_t i = from; i < samples.size(); ++i) {
    const SensorSample& smp = samples[i];
    const double t = smp.t_s;
    if (smp.kind == SensorKind::leg_contact) {
      int mask = static_cast<int>(smp.v[1]);
      int n = 0;
      for (; mask; mask &= mask - 1) ++n;
      legs_closed_ = n;
    } else if (smp.kind == SensorKind::altimeter) {
      altimeter_valid_ = smp.v[1] > 0.5;
      // Out of range: below the shortest range reads as contact, beyond the longest as far.
      altimeter_m_ = altimeter_valid_ ? smp.v[0] : (smp.v[1] < -0.5 ? -1.0 : 1e9);
    } else if (smp.kind == SensorKind::imu) {
      const double rate = std::sqrt(smp.v[0] * smp.v[0] + smp.v[1] * smp.v[1] + smp.v[2] * smp.v[2]);
      if (phase_ == MissionPhase::engines_off) {
        if (rate < deg2rad(3)) {
          if (calm_since_ < 0) calm_since_ = t;
          if (t - calm_since_ >= 0.5 - 1e-9) enter(MissionPhase::landed, t);
        } else {
          calm_since_ = -1;
        }
      }
    } else {
      continue;
    }
    // Conditions evaluated at every leg-switch / altimeter / IMU sample (200 Hz).
    switch (phase_) {
      case MissionPhase::takeoff: {
        const bool up = legs_closed_ == 0 && altimeter_valid_ && altimeter_m_ > p_.liftoff_altimeter_m;
        if (!up) {
          cond_since_ = -1;
        } else {
          if (cond_since_ < 0) cond_since_ = t;
          if (t - cond_since_ >= p_.touchdown_debounce_s - 1e-9) enter(MissionPhase::flight, t);
        }
        break;
      }
      case MissionPhase::terminal_descent:
      case MissionPhase::abort:
        detect_touchdown(t);
        break;
      case MissionPhase::touchdown:
        if (t - t_idle_ >= p_.idle_time_s - 1e-9) {
          engine_on_ = false;
          t_engines_off_ = t;
          enter(MissionPhase::engines_off, t);
        }
        break;
      default:
        break;
    }
  }
}

void MissionManager::detect_touchdown(double t) {
  const bool low = altimeter_m_ <= p_.touchdown_altimeter_max_m;
  const bool contact = low && legs_closed_ >= p_.touchdown_leg_switches_min;
  const bool stalled = low && v_down_est_ < p_.touchdown_stall_speed_m_s;
  if (!contact) cond_since_ = -1;
  else if (cond_since_ < 0) cond_since_ = t;
  if (!stalled) stall_since_ = -1;
  else if (stall_since_ < 0) stall_since_ = t;
  if ((contact && t - cond_since_ >= p_.touchdown_debounce_s - 1e-9) ||
      (stalled && t - stall_since_ >= p_.touchdown_stall_s - 1e-9)) {
    t_touchdown_ = t;
    t_idle_ = t;
    idle_ = true;
    enter(MissionPhase::touchdown, t);
  }
}

void MissionManager::on_control_instant(double t_s, const State& x_est, FlightPlan& plan) {
  v_down_est_ = x_est(ix::vel + 2);
  if (phase_ == MissionPhase::flight && t_s >= plan.terminal_descent_start_s() - 1e-9)
    enter(MissionPhase::terminal_descent, t_s);
  if (phase_ != MissionPhase::flight && phase_ != MissionPhase::terminal_descent) return;
  const Vec4 q = x_est.segment<4>(ix::q);
  const Vec3 p = x_est.segment<3>(ix::pos);
  std::string why;
  if (tilt_from_vertical(q.normalized()) > p_.abort_tilt_rad) why = "estimated tilt above the abort limit";
  else if (x_est.segment<3>(ix::omega).norm() > p_.abort_body_rate_rad_s) why = "estimated body rate above the abort limit";
  else if ((p - plan.position(t_s)).norm() > p_.abort_position_error_m) why = "estimated position error above the abort limit";
  if (why.empty()) return;
  aborted_ = true;
  abort_reason_ = why;
  enter(MissionPhase::abort, t_s);
  if (p_.abort_action == "hold") {
    plan.hold(t_s, p);
  } else if (p_.abort_action == "cut" && altimeter_m_ < p_.abort_cut_below_height_m) {
    idle_ = true;
    engine_on_ = false;
    t_engines_off_ = t_s;
    enter(MissionPhase::engines_off, t_s);
  } else {
    plan.land_here(t_s, p);
  }
}

}  // namespace vtvl
