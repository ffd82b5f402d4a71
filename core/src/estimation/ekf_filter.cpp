// The EKF: setup from the vehicle file, reset, the update loop over the
// sensor samples, outputs (see vtvl/ekf.hpp).
#include <algorithm>
#include <cmath>

#include "estimation/ekf_actuator.hpp"
#include "estimation/ekf_math.hpp"
#include "estimation/ekf_navigation.hpp"
#include "vtvl/ekf.hpp"
#include "vtvl/mass_properties.hpp"

namespace vtvl {

using namespace ekf_detail;

namespace {

enum Gate { kAttitude = 0, kPosition = 1, kEncoder = 2, kLoadCell = 5, kGates = 6 };

bool finite_sample(const SensorSample& s) {
  if (!std::isfinite(s.t_s)) return false;
  for (double v : s.v)
    if (!std::isfinite(v)) return false;
  return true;
}

}  // namespace

struct Ekf::Impl {
  EkfSettings settings;
  VehicleParams vehicle;
  NavModel nav_model;
  ActuatorModel act_model;
  bool is_setup = false;
  bool is_reset = false;
  double sigma_att = 0, sigma_pos = 0, sigma_vel = 0, sigma_enc = 0, sigma_load = 0, gyro_sample_var = 0;
  double dry_mass_kg = 0;
  double fuel_flow_idle_kg_s = 0;      // all engines [kg/s]
  double fuel_flow_per_ratio_kg_s = 0; // all engines per unit throttle ratio [kg/s]
  double gate[7] = {0, 0, 0, 0, 0, 0, 0};  // chi-square gate by dof

  // Filter state (plain values: copied as the backup of an update).
  struct Core {
    double t = 0;
    NavState nav;
    ActuatorState act;
    double fuel_kg = 0;
    Vec3 last_w = Vec3::Zero(), last_f = Vec3::Zero();
    bool have_imu = false;
    int streak[kGates] = {0, 0, 0, 0, 0, 0};
  } c, backup;
  State x_out = State::Zero();
  EkfInfo info;

  void advance(double t_new, const SensorSample* imu, const std::vector<EkfCommand>* cmds, const Input& u_held);
  void attitude_update(const SensorSample& s);
  void position_update(const SensorSample& s);
  void encoder_update(const SensorSample& s);
  void load_cell_update(const SensorSample& s);
  bool pass(int kind, int dof, double nis, bool applied, bool forced);
  void build_output();
  bool all_finite() const;
  EkfStatus run(double t_end_s, const std::vector<SensorSample>& samples, const std::vector<EkfCommand>* cmds,
                const Input& u_held);
};

Ekf::Ekf() : impl_(std::make_unique<Impl>()) {}
Ekf::~Ekf() = default;

void Ekf::setup(const VehicleParams& v, const EkfSettings& settings) {
  settings.validate();
  Impl& m = *impl_;
  m.settings = settings;
  m.vehicle = v;
  const SensorParams& sp = v.sensors;
  // Values of the hardware as the plant's "mismatch" configuration resolves
  // them (the vehicle file's effects override the base values).
  const PlantConfig hw = make_plant_config(v, "mismatch");

  NavParams np;
  np.frame = make_local_frame(Geodetic{v.site.latitude_rad, v.site.longitude_rad, v.site.altitude_m});
  np.earth_rate_ned = settings.earth_rotation ? np.frame.ecef_to_ned_vector(earth_rate_ecef_rad_s()) : Vec3::Zero();
  np.gravity_override_m_s2 = settings.gravity_override_m_s2;
  np.gyro_psd = sp.gyro_noise_density_rad_s_sqrt_hz * sp.gyro_noise_density_rad_s_sqrt_hz;
  np.accel_psd = sp.accel_noise_density_m_s2_sqrt_hz * sp.accel_noise_density_m_s2_sqrt_hz;
  np.bias_sigma = sp.gyro_bias_instability_rad_s;
  np.bias_tau_s = settings.gyro_bias_correlation_time_s;
  m.nav_model.setup(np);

  ActuatorParams ap;
  ap.filter_tau_s = 1.0 / (2 * kPi * v.command_filter_cutoff_hz);
  ap.motor = settings.model_motor;
  ap.motor_tau_s = hw.motor_time_constant_s;
  ap.motor_rate_limit_rad_s = settings.model_motor ? hw.motor_rate_limit_rad_s : 0.0;
  ap.backlash = settings.model_backlash;
  ap.half_width_rad = hw.backlash_half_width_rad;
  ap.eps_rad = settings.backlash_smoothing_rad;
  ap.compliance = settings.model_compliance;
  for (int i = 0; i < 3; ++i) {
    ap.servo_wn_rad_s(i) = 2 * kPi * hw.servo[i].natural_freq_hz;
    ap.servo_zeta(i) = hw.servo[i].damping_ratio;
  }
  ap.flex_wn_rad_s = 2 * kPi * hw.compliance_params.natural_freq_hz;
  ap.flex_zeta = hw.compliance_params.damping_ratio;
  ap.motor_travel_limits_rad = v.motor_travel_limits_rad;
  ap.kc = hw.throttle_kc;
  ap.ke = hw.throttle_ke;
  ap.thrust_max_each_N = v.thrust_max_each_N;
  ap.h_nominal_s = 1.0 / (sp.imu_rate_hz * settings.actuator_substeps);
  ap.substeps = settings.actuator_substeps;
  const double qp = settings.play_noise_rad_sqrt_s, qg = settings.gimbal_accel_noise_rad_s_sqrt_s,
               qf = settings.flex_accel_noise_rad_s_sqrt_s;
  ap.q_axis << qp * qp, 0, qg * qg, 0, qf * qf;
  ap.q_throttle_rate = settings.throttle_accel_noise_sqrt_s * settings.throttle_accel_noise_sqrt_s;
  m.act_model.setup(ap);

  m.sigma_att = sp.attitude_noise_rad;
  m.sigma_pos = sp.position_noise_m;
  m.sigma_vel = sp.velocity_noise_m_s;
  m.sigma_enc = sp.gimbal_encoder_noise_rad;
  m.sigma_load = sp.load_cell_noise_N;
  m.gyro_sample_var = np.gyro_psd * sp.imu_rate_hz;
  m.dry_mass_kg = dry_mass_properties(v).mass_kg;
  const double n_eng = static_cast<double>(engine_mounts(v).size());
  m.fuel_flow_idle_kg_s = n_eng * v.fuel_idle_kg_s;
  m.fuel_flow_per_ratio_kg_s = n_eng * v.fuel_per_thrust_kg_per_N_s * v.thrust_max_each_N;
  for (int k = 1; k <= 6; ++k) m.gate[k] = chi2_quantile_wh(k, settings.nis_gate_z);
  m.is_setup = true;
  m.is_reset = false;
  m.info = EkfInfo{};
}

EkfCovariance Ekf::initial_covariance() const {
  const EkfSettings& s = impl_->settings;
  EkfCovariance P = EkfCovariance::Zero();
  auto set = [&](int at, int n, double sigma) {
    for (int i = 0; i < n; ++i) P(at + i, at + i) = sigma * sigma;
  };
  set(ie::att, 3, s.initial_attitude_sigma_rad);
  set(ie::pos, 3, s.initial_position_sigma_m);
  set(ie::vel, 3, s.initial_velocity_sigma_m_s);
  set(ie::gyro_bias, 3, s.initial_gyro_bias_sigma_rad_s);
  for (int i = 0; i < 3; ++i) {
    const int a = ie::axis + ie::axis_size * i;
    set(a + ie::play, 1, s.initial_gimbal_sigma_rad);
    set(a + ie::gimbal, 1, s.initial_gimbal_sigma_rad);
    set(a + ie::gimbal_rate, 1, s.initial_gimbal_rate_sigma_rad_s);
    set(a + ie::flex, 1, s.initial_gimbal_sigma_rad);
    set(a + ie::flex_rate, 1, s.initial_gimbal_rate_sigma_rad_s);
  }
  set(ie::throttle, 1, s.initial_throttle_sigma);
  set(ie::throttle_rate, 1, s.initial_throttle_rate_sigma);
  return P;
}

void Ekf::reset(double t_s, const State& x0, const Vec3& bias, double fuel_kg) {
  reset(t_s, x0, bias, fuel_kg, initial_covariance());
}

void Ekf::reset(double t_s, const State& x0, const Vec3& bias, double fuel_kg, const EkfCovariance& P0) {
  Impl& m = *impl_;
  if (!m.is_setup) return;
  Impl::Core& c = m.c;
  c = Impl::Core{};
  c.t = t_s;
  c.nav.q = Vec4(x0.segment<4>(ix::q)).normalized();
  c.nav.p = x0.segment<3>(ix::pos);
  c.nav.v = x0.segment<3>(ix::vel);
  c.nav.b = bias;
  c.nav.P = P0.topLeftCorner<ie::nav, ie::nav>();
  // Until an IMU sample arrives: the gyro and accelerometer of the given rates at rest.
  const Mat3 R = quat_to_rotation<double>(c.nav.q);
  c.last_w = Vec3(x0.segment<3>(ix::omega)) + bias + R.transpose() * m.nav_model.params().earth_rate_ned;
  c.last_f = -(R.transpose() * m.nav_model.gravity_ned(c.nav.p));
  c.have_imu = false;
  ActuatorState& a = c.act;
  for (int i = 0; i < 3; ++i) {
    const double g = x0(ix::gimbal + i), gr = x0(ix::gimbal_rate + i);
    a.cmd(i) = g;
    a.motor(i) = g;
    a.axis[i] << g, g, gr, g, gr;
    const int k = ie::axis + ie::axis_size * i;
    a.P_axis[i] = P0.block<ie::axis_size, ie::axis_size>(k, k);
  }
  a.throttle << x0(ix::throttle), x0(ix::throttle_rate);
  a.cmd(3) = m.act_model.sigma(x0(ix::throttle));
  a.P_throttle = P0.block<2, 2>(ie::throttle, ie::throttle);
  c.fuel_kg = fuel_kg < 0 ? m.vehicle.fuel_initial_kg : fuel_kg;
  m.info = EkfInfo{};
  m.info.status = EkfStatus::ok;
  m.is_reset = true;
  m.build_output();
}

void Ekf::Impl::advance(double t_new, const SensorSample* imu, const std::vector<EkfCommand>* cmds,
                        const Input& u_held) {
  const double dt = t_new - c.t;
  Vec3 w1 = c.last_w, f1 = c.last_f;
  if (imu) {
    w1 = Vec3(imu->v[0], imu->v[1], imu->v[2]);
    f1 = Vec3(imu->v[3], imu->v[4], imu->v[5]);
  }
  if (dt > 1e-12) {
    // Without an earlier sample the first one stands for the whole interval.
    const Vec3 w0 = c.have_imu || !imu ? c.last_w : w1;
    const Vec3 f0 = c.have_imu || !imu ? c.last_f : f1;
    nav_model.propagate(c.nav, dt, w0, f0, w1, f1);
    // Actuators under the command(s) in force, split at command switches.
    double t = c.t;
    while (t < t_new - 1e-12) {
      Input u = u_held;
      double t_next = t_new;
      if (cmds && !cmds->empty()) {
        u = cmds->front().u;
        for (const EkfCommand& e : *cmds) {
          if (e.t_s <= t + 1e-12) u = e.u;
          else {
            t_next = std::min(t_next, e.t_s);
            break;
          }
        }
      }
      act_model.propagate(c.act, t_next - t, u);
      const double ratio = std::clamp(u(iu::throttle), 0.0, 1.0);
      c.fuel_kg = std::max(0.0, c.fuel_kg - (t_next - t) * (fuel_flow_idle_kg_s + fuel_flow_per_ratio_kg_s * ratio));
      t = t_next;
    }
    c.t = t_new;
  }
  if (imu) {
    c.last_w = w1;
    c.last_f = f1;
    c.have_imu = true;
    ++info.imu_samples;
  }
}

bool Ekf::Impl::pass(int kind, int dof, double nis, bool applied, bool forced) {
  if (applied) {
    info.nis += nis;
    info.nis_dof += dof;
    if (forced) ++info.forced_accepts;
    c.streak[kind] = 0;
  } else {
    ++c.streak[kind];
  }
  return applied;
}

void Ekf::Impl::attitude_update(const SensorSample& s) {
  Vec4 qm(s.v[0], s.v[1], s.v[2], s.v[3]);
  if (!(qm.norm() > 0.5)) {
    ++info.non_finite_samples;
    return;
  }
  qm.normalize();
  const Eigen::Matrix<double, 3, 1> r = quat_log(quat_multiply<double>(quat_conjugate(c.nav.q), qm));
  Eigen::Matrix<double, 3, ie::nav> H = Eigen::Matrix<double, 3, ie::nav>::Zero();
  H.block<3, 3>(0, ie::att).setIdentity();
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity() * (sigma_att * sigma_att);
  const bool force = c.streak[kAttitude] >= settings.max_consecutive_rejections;
  double nis = 0;
  NavVec dx = NavVec::Zero();
  const bool ok = joseph_update<ie::nav, 3>(c.nav.P, H, R, r, gate[3], force, nis, dx);
  info.nis_attitude = nis;
  if (pass(kAttitude, 3, nis, ok, force)) {
    NavModel::inject(c.nav, dx);
    ++info.attitude_accepted;
  } else {
    ++info.attitude_rejected;
  }
}

void Ekf::Impl::position_update(const SensorSample& s) {
  Eigen::Matrix<double, 6, 1> r;
  for (int i = 0; i < 3; ++i) {
    r(i) = s.v[i] - c.nav.p(i);
    r(3 + i) = s.v[3 + i] - c.nav.v(i);
  }
  Eigen::Matrix<double, 6, ie::nav> H = Eigen::Matrix<double, 6, ie::nav>::Zero();
  H.block<3, 3>(0, ie::pos).setIdentity();
  H.block<3, 3>(3, ie::vel).setIdentity();
  Eigen::Matrix<double, 6, 6> R = Eigen::Matrix<double, 6, 6>::Zero();
  R.diagonal() << Vec3::Constant(sigma_pos * sigma_pos), Vec3::Constant(sigma_vel * sigma_vel);
  const bool force = c.streak[kPosition] >= settings.max_consecutive_rejections;
  double nis = 0;
  NavVec dx = NavVec::Zero();
  const bool ok = joseph_update<ie::nav, 6>(c.nav.P, H, R, r, gate[6], force, nis, dx);
  info.nis_position = nis;
  if (pass(kPosition, 6, nis, ok, force)) {
    NavModel::inject(c.nav, dx);
    ++info.position_accepted;
  } else {
    ++info.position_rejected;
  }
}

void Ekf::Impl::encoder_update(const SensorSample& s) {
  for (int i = 0; i < 3; ++i) {
    Eigen::Matrix<double, 1, 1> r;
    r(0) = s.v[i] - c.act.axis[i](ie::gimbal);
    Eigen::Matrix<double, 1, 5> H = Eigen::Matrix<double, 1, 5>::Zero();
    H(0, ie::gimbal) = 1;
    Eigen::Matrix<double, 1, 1> R;
    R(0, 0) = sigma_enc * sigma_enc;
    const bool force = c.streak[kEncoder + i] >= settings.max_consecutive_rejections;
    double nis = 0;
    Vec5 dx = Vec5::Zero();
    const bool ok = joseph_update<5, 1>(c.act.P_axis[i], H, R, r, gate[1], force, nis, dx);
    if (pass(kEncoder + i, 1, nis, ok, force)) {
      c.act.axis[i] += dx;
      if (!act_model.params().compliance) {
        c.act.axis[i](ie::flex) = c.act.axis[i](ie::gimbal);
        c.act.axis[i](ie::flex_rate) = c.act.axis[i](ie::gimbal_rate);
      }
      ++info.encoder_accepted;
    } else {
      ++info.encoder_rejected;
    }
  }
}

void Ekf::Impl::load_cell_update(const SensorSample& s) {
  const double xi = c.act.throttle(0);
  const double T = act_model.params().thrust_max_each_N;
  Eigen::Matrix<double, 1, 1> r;
  r(0) = s.v[0] - act_model.sigma(xi) * T;
  Eigen::Matrix<double, 1, 2> H;
  H << act_model.sigma_slope(xi) * T, 0;
  Eigen::Matrix<double, 1, 1> R;
  R(0, 0) = sigma_load * sigma_load;
  const bool force = c.streak[kLoadCell] >= settings.max_consecutive_rejections;
  double nis = 0;
  Vec2 dx = Vec2::Zero();
  const bool ok = joseph_update<2, 1>(c.act.P_throttle, H, R, r, gate[1], force, nis, dx);
  if (pass(kLoadCell, 1, nis, ok, force)) {
    c.act.throttle += dx;
    ++info.load_cell_accepted;
  } else {
    ++info.load_cell_rejected;
  }
}

void Ekf::Impl::build_output() {
  State& x = x_out;
  x.segment<4>(ix::q) = c.nav.q;
  const Mat3 R = quat_to_rotation<double>(c.nav.q);
  x.segment<3>(ix::omega) = c.last_w - c.nav.b - R.transpose() * nav_model.params().earth_rate_ned;
  x.segment<3>(ix::pos) = c.nav.p;
  x.segment<3>(ix::vel) = c.nav.v;
  const bool flex = act_model.params().compliance;
  for (int i = 0; i < 3; ++i) {
    x(ix::gimbal + i) = c.act.axis[i](flex ? ie::flex : ie::gimbal);
    x(ix::gimbal_rate + i) = c.act.axis[i](flex ? ie::flex_rate : ie::gimbal_rate);
  }
  x(ix::throttle) = c.act.throttle(0);
  x(ix::throttle_rate) = c.act.throttle(1);
}

bool Ekf::Impl::all_finite() const {
  bool ok = x_out.allFinite() && c.nav.P.allFinite() && c.nav.b.allFinite() && c.act.P_throttle.allFinite() &&
            c.act.cmd.allFinite() && c.act.motor.allFinite() && std::isfinite(c.fuel_kg);
  for (int i = 0; i < 3; ++i) ok = ok && c.act.axis[i].allFinite() && c.act.P_axis[i].allFinite();
  return ok;
}

EkfStatus Ekf::Impl::run(double t_end_s, const std::vector<SensorSample>& samples,
                         const std::vector<EkfCommand>* cmds, const Input& u_in) {
  if (!is_setup || !is_reset) return info.status = EkfStatus::not_setup;
  backup = c;
  const EkfInfo info_before = info;
  info.nis = 0;
  info.nis_dof = 0;
  Input u = u_in;
  if (!u.allFinite()) u = c.act.cmd;  // hold what the actuators were last driven to
  if (cmds && cmds->empty()) cmds = nullptr;
  for (const SensorSample& s : samples) {
    if (!finite_sample(s)) {
      ++info.non_finite_samples;
      continue;
    }
    double t = s.t_s;
    if (t > t_end_s + 1e-9) continue;  // belongs to the next update
    if (t < c.t - 1e-9) {
      ++info.late_samples;
      t = c.t;
    }
    const bool is_imu = s.kind == SensorKind::imu;
    const bool use = is_imu || s.kind == SensorKind::attitude || s.kind == SensorKind::position ||
                     (s.kind == SensorKind::encoder && settings.use_encoders) ||
                     (s.kind == SensorKind::load_cell && settings.use_load_cell);
    if (!use) continue;
    advance(t, is_imu ? &s : nullptr, cmds, u);
    switch (s.kind) {
      case SensorKind::imu: break;
      case SensorKind::attitude: attitude_update(s); break;
      case SensorKind::position: position_update(s); break;
      case SensorKind::encoder: encoder_update(s); break;
      case SensorKind::load_cell: load_cell_update(s); break;
      case SensorKind::altimeter:    // height and contact: the flight software's
      case SensorKind::leg_contact:  // mission logic reads them, not the EKF
        break;
    }
  }
  advance(t_end_s, nullptr, cmds, u);
  if (repair_spd<ie::nav>(c.nav.P)) ++info.covariance_repairs;
  for (int i = 0; i < 3; ++i)
    if (repair_spd<5>(c.act.P_axis[i])) ++info.covariance_repairs;
  if (repair_spd<2>(c.act.P_throttle)) ++info.covariance_repairs;
  build_output();
  if (!all_finite()) {
    c = backup;
    const long nf = info.non_finite_samples;
    info = info_before;
    info.non_finite_samples = nf;
    build_output();
    return info.status = EkfStatus::non_finite;
  }
  return info.status = EkfStatus::ok;
}

EkfStatus Ekf::update(double t_end_s, const std::vector<SensorSample>& samples, const Input& u_held) {
  return impl_->run(t_end_s, samples, nullptr, u_held);
}

EkfStatus Ekf::update(double t_end_s, const std::vector<SensorSample>& samples,
                      const std::vector<EkfCommand>& commands) {
  const Input u_last = commands.empty() ? Input(Input::Constant(std::nan(""))) : commands.back().u;
  return impl_->run(t_end_s, samples, &commands, u_last);
}

double Ekf::time_s() const { return impl_->c.t; }
const State& Ekf::state() const { return impl_->x_out; }
Vec3 Ekf::gyro_bias_rad_s() const { return impl_->c.nav.b; }
Vec3 Ekf::motor_rad() const { return impl_->c.act.motor; }

Vec3 Ekf::play_rad() const {
  Vec3 p;
  for (int i = 0; i < 3; ++i) p(i) = impl_->c.act.axis[i](ie::play);
  return p;
}

Vec3 Ekf::gimbal_rad() const {
  Vec3 g;
  for (int i = 0; i < 3; ++i) g(i) = impl_->c.act.axis[i](ie::gimbal);
  return g;
}

EkfCovariance Ekf::covariance() const {
  const Impl& m = *impl_;
  EkfCovariance P = EkfCovariance::Zero();
  P.topLeftCorner<ie::nav, ie::nav>() = m.c.nav.P;
  for (int i = 0; i < 3; ++i) {
    const int k = ie::axis + ie::axis_size * i;
    P.block<ie::axis_size, ie::axis_size>(k, k) = m.c.act.P_axis[i];
  }
  P.block<2, 2>(ie::throttle, ie::throttle) = m.c.act.P_throttle;
  return P;
}

Mat3 Ekf::omega_covariance() const {
  const Impl& m = *impl_;
  return m.c.nav.P.block<3, 3>(ie::gyro_bias, ie::gyro_bias) + m.gyro_sample_var * Mat3::Identity();
}

double Ekf::mass_kg() const { return impl_->dry_mass_kg + impl_->c.fuel_kg; }
double Ekf::fuel_kg() const { return impl_->c.fuel_kg; }
const EkfInfo& Ekf::info() const { return impl_->info; }
const EkfSettings& Ekf::settings() const { return impl_->settings; }

}  // namespace vtvl
