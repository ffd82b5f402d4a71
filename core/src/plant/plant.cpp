// The high-fidelity plant: right-hand side, stepping with sensor events,
// ground contact. See vtvl/plant.hpp for the model.
#include "vtvl/plant.hpp"

#include <algorithm>
#include <cmath>

#include "vtvl/atmosphere.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/quaternion.hpp"
#include "vtvl/seeds.hpp"

namespace vtvl {

namespace {

constexpr double kBiasCorrelationTime_s = 100.0;  // Gauss-Markov bias wander (assumed)
constexpr double kFootRadius_m = 0.20;            // landing feet radius about body x (assumed)
constexpr double kFootStation_m = 0.0;            // body-x station of the feet (assumed)
constexpr double kGroundFriction = 0.6;           // Coulomb friction coefficient (assumed)
constexpr double kFrictionSlip_m_s = 0.01;        // regularisation speed of friction [m/s]
constexpr double kGroundDeflection_m = 0.002;     // static deflection under the full weight [m]
constexpr double kGroundDamping = 0.6;            // damping ratio of the contact [-]
constexpr double kFastMotorTau_s = 1e-3;          // motor time constant when only its rate limit is on

}  // namespace

struct Plant::Impl {
  VehicleParams vehicle;
  ScenarioParams scenario;
  VehicleModel model;  // mass properties and throttle maps of the vehicle file
  std::vector<EngineGeometry> engines;
  double gimbal_frame_inertia = 0;
  Mat3 R_ned_to_ecef, R_ecef_to_ned;
  Vec3 site_ecef;
  Vec3 earth_rate_ned;
  Vec3 earth_rate_ecef;
  std::array<Vec3, 4> feet_body;
  double k_foot = 0, c_foot = 0;
  double air_density = 1.225;
  double flat_g = 9.8;
  Vec3 initial_position_ned = Vec3::Zero();

  WindModel wind;
  bool wind_on = true;
  NormalSource rng_gyro, rng_accel, rng_att, rng_pos, rng_enc, rng_load, rng_bias;
  Vec3 bias_gm = Vec3::Zero();

  DormandPrince54 dp;
  std::deque<std::pair<double, double>> throttle_history;  // (time, throttle command) for the delay
  double throttle_before_history = 0;
  Input u_held = Input::Zero();
  // Mass properties frozen over one sensor tick (5 ms; the fuel burnt in it
  // changes the mass by about 3e-6 of itself): the right-hand side is hot.
  MassProperties mp_tick;
  Mat3 J_inv_tick = Mat3::Identity();
  Mat3 R_misalignment = Mat3::Identity();
  std::vector<Vec3> engine_y_axes;   // install * e_y per engine (trim servo axis)
  void freeze_mass(double fuel, const Vec3& cg_offset) {
    mp_tick = model.mass_properties(fuel);
    mp_tick.cg_body_m += cg_offset;
    J_inv_tick = mp_tick.inertia_kgm2.inverse();
  }
  double next_imu = 0, next_att = 0, next_pos = 0;  // next sample instants [s]
  long n_imu = 0, n_att = 0, n_pos = 0;             // samples taken (instants are counts x periods)
  bool was_on_ground = true;
  double dt_imu = 0.005, dt_att = 0.02, dt_pos = 0.1;

  Impl(const VehicleParams& v, const ScenarioParams& s)
      : vehicle(v), scenario(s), model(v), wind(s.wind, 0, 0) {}

  double delayed_throttle(double t, double delay) const {
    if (delay <= 0) return u_held(iu::throttle);
    const double tq = t - delay;
    double val = throttle_before_history;
    for (const auto& h : throttle_history) {
      if (h.first <= tq + 1e-12) val = h.second;
      else break;
    }
    return val;
  }
};

namespace {

struct Forces {
  Vec3 force_body = Vec3::Zero();       // thrust + drag, body [N]
  Vec3 moment_body = Vec3::Zero();      // about the true CG, body [N m]
  Vec3 contact_ned = Vec3::Zero();      // ground reaction, NED [N]
  Vec3 contact_moment_body = Vec3::Zero();
  double thrust_each = 0;               // [N]
  double fuel_flow = 0;                 // [kg/s]
  bool contact = false;
  double height = 0;                    // feet height above ground [m]
};

}  // namespace

// The right-hand side. `u` is the held command; `turb_ned` the held turbulence.
static void plant_rhs(const Plant::Impl& m, const PlantConfig& cfg, double ground_down, double t, const VecX& x,
                      VecX& dx, Forces* out_forces, Vec3* out_wind) {
  const Vec4 q = x.segment<4>(px::q).normalized();
  const Mat3 R = quat_to_rotation<double>(q);  // body -> site NED
  const Vec3 w_i = x.segment<3>(px::omega_i);
  const Vec3 w_rel = w_i - R.transpose() * m.earth_rate_ned;
  const Vec3 dr = x.segment<3>(px::dr);
  const Vec3 v_ecef = x.segment<3>(px::v);
  const Vec3 p_ned = m.R_ecef_to_ned * dr;
  const Vec3 v_ned = m.R_ecef_to_ned * v_ecef;
  const double fuel = x(px::fuel);
  const VehicleParams& veh = m.vehicle;

  const MassProperties& mp = m.mp_tick;

  dx.setZero();
  // Command filter (section 4: first order at the cutoff) on the clamped commands.
  const double tau_f = 1.0 / (2 * kPi * cfg.command_filter_cutoff_hz);
  Input u_in;
  for (int i = 0; i < 3; ++i)
    u_in(i) = std::clamp(m.u_held(i), -veh.command_limits_rad(i), veh.command_limits_rad(i));
  u_in(3) = std::clamp(m.delayed_throttle(t, cfg.throttle_delay_s), 0.0, 1.0);
  for (int i = 0; i < 4; ++i) dx(px::cmd + i) = (u_in(i) - x(px::cmd + i)) / tau_f;

  Vec3 reaction = Vec3::Zero();  // servo reaction torques on the body
  Vec3 gimbal_acc;
  for (int i = 0; i < 3; ++i) {
    // Servo motor: first-order lag and/or rate limit; without either it is the command.
    double dm;
    if (cfg.motor_lag || cfg.motor_rate_limit) {
      const double tau = cfg.motor_lag ? cfg.motor_time_constant_s : kFastMotorTau_s;
      dm = (x(px::cmd + i) - x(px::motor + i)) / std::max(tau, 1e-6);
      if (cfg.motor_rate_limit) dm = std::clamp(dm, -cfg.motor_rate_limit_rad_s, cfg.motor_rate_limit_rad_s);
    } else {
      dm = dx(px::cmd + i);
    }
    dx(px::motor + i) = dm;
    // Backlash (play operator): the gimbal side moves only while the motor pushes on a flank.
    double dplay = dm;
    if (cfg.backlash) {
      const double gap = x(px::motor + i) - x(px::play + i);
      const double hw = cfg.backlash_half_width_rad(i);
      const bool pushing = (gap >= hw && dm > 0) || (gap <= -hw && dm < 0);
      dplay = pushing ? dm : 0.0;
    }
    dx(px::play + i) = dplay;
    // Eq. 10: spring-damper from the gimbal side of the play to the gimbal inertia.
    const double wn = 2 * kPi * cfg.servo[i].natural_freq_hz, z = cfg.servo[i].damping_ratio;
    const double acc = wn * wn * (x(px::play + i) - x(px::gimbal + i)) - 2 * z * wn * x(px::gimbal_rate + i);
    gimbal_acc(i) = acc;
    dx(px::gimbal + i) = x(px::gimbal_rate + i);
    dx(px::gimbal_rate + i) = acc;
    // Mount compliance: the thrust axis follows the gimbal through a flex.
    if (cfg.compliance) {
      const double wc = 2 * kPi * cfg.compliance_params.natural_freq_hz, zc = cfg.compliance_params.damping_ratio;
      dx(px::flex + i) = x(px::flex_rate + i);
      dx(px::flex_rate + i) = wc * wc * (x(px::gimbal + i) - x(px::flex + i)) - 2 * zc * wc * x(px::flex_rate + i);
    } else {
      dx(px::flex + i) = x(px::gimbal_rate + i);
      dx(px::flex_rate + i) = acc;
    }
  }
  const Vec3 axis_angle = cfg.compliance ? Vec3(x.segment<3>(px::flex)) : Vec3(x.segment<3>(px::gimbal));

  // Throttle (eqs. 4-5) with the plant's constants, thrust (eq. 6) with scale
  // and ground effect.
  const double ke = cfg.throttle_ke, kc = cfg.throttle_kc;
  const double xi = x(px::throttle);
  const double sigma = std::max(0.0, (std::exp(ke * xi) - 1.0) / (std::exp(ke) - 1.0));
  dx(px::throttle) = x(px::throttle_rate);
  dx(px::throttle_rate) = kc * (x(px::cmd + 3) - sigma) - kc * x(px::throttle_rate);

  // Feet and height above ground.
  double height = 1e9;
  for (const Vec3& f : m.feet_body) {
    const Vec3 pf = p_ned + R * (f - mp.cg_body_m);
    height = std::min(height, ground_down - pf(2));
  }
  double thrust = fuel > 0 ? sigma * veh.thrust_max_each_N * cfg.thrust_scale : 0.0;
  if (cfg.ground_effect_gain > 0)
    thrust *= 1.0 + cfg.ground_effect_gain * std::exp(-std::max(0.0, height) / cfg.ground_effect_height_m);

  Forces fr;
  fr.thrust_each = thrust;
  fr.height = height;
  const Mat3 R_gimbal = m.R_misalignment * rot_z(axis_angle(2)) * rot_y(axis_angle(1));
  const Mat3 R_gimbal_servo = cfg.compliance ? Mat3(rot_z(x(px::gimbal + 2)) * rot_y(x(px::gimbal + 1))) : R_gimbal;
  const double Jg = m.gimbal_frame_inertia, Je = veh.engine_inertia_own_yy_kgm2;
  const Vec3 local(std::cos(axis_angle(0)), 0, -std::sin(axis_angle(0)));  // R_y(dx) e_x
  for (size_t k = 0; k < m.engines.size(); ++k) {
    const EngineGeometry& e = m.engines[k];
    const Vec3 dir = R_gimbal * (e.install * local);
    const Vec3 f = thrust * dir;
    fr.force_body += f;
    fr.moment_body += (e.position_body_m - mp.cg_body_m).cross(f);
    // Trim servo reaction about the engine's own (radial) y axis.
    reaction -= (Je * gimbal_acc(0)) * (R_gimbal_servo * m.engine_y_axes[k]);
  }
  // Pitch (about the yawed y axis) and yaw (about body z) servo reactions.
  reaction -= Jg * gimbal_acc(1) * (rot_z(x(px::gimbal + 2)) * Vec3::UnitY());
  reaction -= Jg * gimbal_acc(2) * Vec3::UnitZ();
  fr.moment_body += reaction;
  fr.fuel_flow = fuel > 0 ? static_cast<double>(m.engines.size()) * (veh.fuel_idle_kg_s + veh.fuel_per_thrust_kg_per_N_s * thrust) : 0.0;

  // Wind and drag (air-relative velocity, centre of pressure).
  Vec3 wind = Vec3::Zero();
  if (m.wind_on) {
    const double h_cg = std::max(0.0, ground_down - p_ned(2));
    wind = m.wind.evaluate(t, h_cg).wind_ned_m_s;
  }
  if (out_wind) *out_wind = wind;
  const Vec3 v_air_body = R.transpose() * (v_ned - wind);
  Vec3 drag;
  for (int i = 0; i < 3; ++i) drag(i) = -0.5 * m.air_density * cfg.cda_body_m2(i) * v_air_body(i) * std::abs(v_air_body(i));
  fr.force_body += drag;
  fr.moment_body += (veh.center_of_pressure_body_m - mp.cg_body_m).cross(drag);

  // Ground contact: spring-damper feet with regularised Coulomb friction.
  if (cfg.ground) {
    for (const Vec3& f : m.feet_body) {
      const Vec3 r = f - mp.cg_body_m;
      const Vec3 pf = p_ned + R * r;
      const double pen = pf(2) - ground_down;
      if (pen <= 0) continue;
      const Vec3 vf = v_ned + R * w_rel.cross(r);
      const double fn = std::max(0.0, m.k_foot * pen + m.c_foot * vf(2));
      if (fn <= 0) continue;
      fr.contact = true;
      const Vec2 vt(vf(0), vf(1));
      const Vec2 ft = -kGroundFriction * fn * vt / std::sqrt(vt.squaredNorm() + kFrictionSlip_m_s * kFrictionSlip_m_s);
      const Vec3 F(ft(0), ft(1), -fn);
      fr.contact_ned += F;
      fr.contact_moment_body += r.cross(R.transpose() * F);
    }
  }
  fr.moment_body += fr.contact_moment_body;

  // Translation in the rotating ECEF frame.
  const Vec3 force_ned = R * fr.force_body + fr.contact_ned;
  Vec3 acc_ecef;
  if (cfg.flat_earth) {
    acc_ecef = m.R_ned_to_ecef * Vec3(0, 0, m.flat_g);
  } else {
    const Vec3 r_ecef = m.site_ecef + dr;
    acc_ecef = cfg.j2 ? gravity_ecef(r_ecef) : Vec3(-wgs84::kGm_m3_s2 * r_ecef / std::pow(r_ecef.norm(), 3) + centrifugal_ecef(r_ecef));
    if (cfg.earth_rotation) acc_ecef -= 2.0 * m.earth_rate_ecef.cross(v_ecef);
    else acc_ecef -= centrifugal_ecef(r_ecef);
  }
  acc_ecef += m.R_ned_to_ecef * force_ned / mp.mass_kg;
  dx.segment<3>(px::dr) = v_ecef;
  dx.segment<3>(px::v) = acc_ecef;

  // Rotation: Euler's equation for the inertial rate; attitude relative to the site NED.
  const Mat3& J = mp.inertia_kgm2;
  dx.segment<3>(px::omega_i) = m.J_inv_tick * (fr.moment_body - w_i.cross(J * w_i));
  dx.segment<4>(px::q) = quat_derivative<double>(Vec4(x.segment<4>(px::q)), w_rel);
  dx(px::fuel) = -fr.fuel_flow;
  if (out_forces) *out_forces = fr;
}

Plant::Plant(const VehicleParams& vehicle, const ScenarioParams& scenario, const PlantConfig& config,
             std::uint64_t seed)
    : impl_(std::make_unique<Impl>(vehicle, scenario)), x_(VecX::Zero(px::n)), cfg_(config) {
  Impl& m = *impl_;
  const Geodetic site{vehicle.site.latitude_rad, vehicle.site.longitude_rad, vehicle.site.altitude_m};
  frame_ = make_local_frame(site);
  m.R_ned_to_ecef = frame_.R_ned_to_ecef;
  m.R_ecef_to_ned = frame_.R_ned_to_ecef.transpose();
  m.site_ecef = frame_.origin_ecef_m;
  m.earth_rate_ecef = config.earth_rotation && !config.flat_earth ? earth_rate_ecef_rad_s() : Vec3::Zero();
  m.earth_rate_ned = m.R_ecef_to_ned * m.earth_rate_ecef;
  for (const EngineMount& e : engine_mounts(vehicle)) {
    m.engines.push_back(EngineGeometry{e.position_body_m, euler_zyx_to_rotation(e.install_euler_rad)});
    m.engine_y_axes.push_back(m.engines.back().install * Vec3::UnitY());
  }
  m.R_misalignment = rot_z(config.thrust_misalignment_rad(1)) * rot_y(config.thrust_misalignment_rad(0));
  m.gimbal_frame_inertia = vtvl::gimbal_frame_inertia(vehicle);
  for (int k = 0; k < 4; ++k) {
    const double a = kPi / 4 + k * kPi / 2;
    m.feet_body[k] = Vec3(kFootStation_m, kFootRadius_m * std::cos(a), kFootRadius_m * std::sin(a));
  }
  m.air_density = isa_density_kg_m3(vehicle.site.altitude_m);
  m.flat_g = config.flat_earth_gravity_m_s2 > 0 ? config.flat_earth_gravity_m_s2 : gravity_ecef(m.site_ecef).norm();
  const double m_full = m.model.mass_properties(vehicle.fuel_initial_kg).mass_kg;
  m.k_foot = m_full * m.flat_g / kGroundDeflection_m / 4.0;
  m.c_foot = 2 * kGroundDamping * std::sqrt(m.k_foot * m_full / 4.0);
  m.wind_on = config.wind && scenario.wind.enabled;
  m.dt_imu = 1.0 / vehicle.sensors.imu_rate_hz;
  m.dt_att = 1.0 / vehicle.sensors.attitude_rate_hz;
  m.dt_pos = 1.0 / vehicle.sensors.position_rate_hz;
  Dp54Settings s;
  s.rtol = config.rtol;
  s.atol = config.atol;
  s.h_max = m.dt_imu;
  m.dp.setup(px::n, s);
  reset(seed);
}

Plant::~Plant() = default;

const IntegratorStats& Plant::integrator_stats() const { return impl_->dp.stats(); }

MassProperties Plant::mass_properties() const {
  MassProperties mp = impl_->model.mass_properties(x_(px::fuel));
  mp.cg_body_m += cfg_.cg_offset_m;
  return mp;
}

void Plant::reset(std::uint64_t seed) {
  Impl& m = *impl_;
  const InitialState& is = m.scenario.initial_state;
  x_.setZero();
  x_.segment<4>(px::q) = is.quaternion_body_to_ned;
  const Mat3 R = quat_to_rotation<double>(is.quaternion_body_to_ned);
  x_.segment<3>(px::omega_i) = is.omega_body_rad_s + R.transpose() * m.earth_rate_ned;
  x_.segment<3>(px::dr) = m.R_ned_to_ecef * is.position_ned_m;
  x_.segment<3>(px::v) = m.R_ned_to_ecef * is.velocity_ned_m_s;
  m.initial_position_ned = is.position_ned_m;
  x_(px::fuel) = m.vehicle.fuel_initial_kg;
  MassProperties mp = m.model.mass_properties(m.vehicle.fuel_initial_kg);
  mp.cg_body_m += cfg_.cg_offset_m;
  // The ground lies under the lowest foot at the initial state.
  double low = -1e9;
  for (const Vec3& f : m.feet_body) low = std::max(low, (is.position_ned_m + R * (f - mp.cg_body_m))(2));
  ground_down_m_ = low;
  for (int i = 0; i < 3; ++i) {
    for (int blk : {px::cmd, px::motor, px::play, px::gimbal, px::flex}) x_(blk + i) = is.gimbal_rad(i);
  }
  // Throttle at hover trim of the real thrust (scale included) unless given.
  const double weight = mp.mass_kg * m.flat_g;
  const double sigma_trim = weight / (m.engines.size() * m.vehicle.thrust_max_each_N * cfg_.thrust_scale);
  const double sigma0 = is.throttle_hover_trim ? std::min(1.0, sigma_trim)
                                               : (std::exp(cfg_.throttle_ke * is.throttle_state) - 1) / (std::exp(cfg_.throttle_ke) - 1);
  x_(px::throttle) = std::log1p(sigma0 * (std::exp(cfg_.throttle_ke) - 1.0)) / cfg_.throttle_ke;
  x_(px::cmd + 3) = sigma0;
  m.u_held = Input::Zero();
  m.u_held.head<3>() = is.gimbal_rad;
  m.u_held(3) = sigma0;
  m.throttle_history.clear();
  m.throttle_before_history = sigma0;
  t_ = 0;
  contact_ = ContactRecord{};
  m.wind.reset(split_seed(seed, 0), 0.0);
  if (m.wind_on) m.wind.step(0.0, std::max(0.0, ground_down_m_ - is.position_ned_m(2)));
  m.rng_gyro.reset(split_seed(seed, 1));
  m.rng_accel.reset(split_seed(seed, 2));
  m.rng_att.reset(split_seed(seed, 3));
  m.rng_pos.reset(split_seed(seed, 4));
  m.rng_enc.reset(split_seed(seed, 5));
  m.rng_load.reset(split_seed(seed, 6));
  m.rng_bias.reset(split_seed(seed, 7));
  m.bias_gm.setZero();
  m.n_imu = m.n_att = m.n_pos = 0;
  m.next_imu = m.dt_imu;
  m.next_att = m.dt_att;
  m.next_pos = m.dt_pos;
  m.was_on_ground = true;
  m.dp.restart();
  m.freeze_mass(x_(px::fuel), cfg_.cg_offset_m);
}

PlantTruth Plant::truth() const {
  const Impl& m = *impl_;
  PlantTruth tr;
  tr.t_s = t_;
  const Vec4 q = x_.segment<4>(px::q).normalized();
  const Mat3 R = quat_to_rotation<double>(q);
  tr.q_body_to_ned = q;
  tr.omega_body_rad_s = Vec3(x_.segment<3>(px::omega_i)) - R.transpose() * m.earth_rate_ned;
  tr.position_ned_m = m.R_ecef_to_ned * Vec3(x_.segment<3>(px::dr));
  tr.velocity_ned_m_s = m.R_ecef_to_ned * Vec3(x_.segment<3>(px::v));
  tr.gimbal_rad = x_.segment<3>(px::gimbal);
  tr.gimbal_rate_rad_s = x_.segment<3>(px::gimbal_rate);
  tr.thrust_axis_rad = cfg_.compliance ? Vec3(x_.segment<3>(px::flex)) : tr.gimbal_rad;
  tr.throttle_state = x_(px::throttle);
  tr.throttle_state_rate = x_(px::throttle_rate);
  tr.fuel_kg = x_(px::fuel);
  VecX dx(px::n);
  Forces fr;
  Vec3 wind;
  plant_rhs(m, cfg_, ground_down_m_, t_, x_, dx, &fr, &wind);
  tr.thrust_total_N = fr.thrust_each * static_cast<double>(m.engines.size());
  tr.wind_ned_m_s = wind;
  const MassProperties mp = mass_properties();
  tr.specific_force_body_m_s2 = (fr.force_body + R.transpose() * fr.contact_ned) / mp.mass_kg;
  tr.height_m = fr.height;
  tr.on_ground = fr.contact;
  return tr;
}

IntegratorStatus Plant::step(double t_end, const Input& u, std::vector<SensorSample>& out) {
  Impl& m = *impl_;
  if (!(t_end > t_)) return IntegratorStatus::ok;
  if (!u.allFinite()) throw std::invalid_argument("Plant::step: non-finite command");
  m.u_held = u;
  if (cfg_.throttle_delay_s > 0) {
    m.throttle_history.emplace_back(t_, u(iu::throttle));
    // Forget what can no longer be reached by the delay.
    while (m.throttle_history.size() > 1 && m.throttle_history[1].first <= t_ - cfg_.throttle_delay_s - 1e-9) {
      m.throttle_before_history = m.throttle_history.front().second;
      m.throttle_history.pop_front();
    }
  }
  m.dp.restart();  // the command changed: f is discontinuous here
  const SensorParams& sp = m.vehicle.sensors;
  const bool noise = cfg_.sensor_noise;
  auto rhs = [&](double t, const VecX& x, VecX& dx) { plant_rhs(m, cfg_, ground_down_m_, t, x, dx, nullptr, nullptr); };
  IntegratorStatus status = IntegratorStatus::ok;
  while (t_ < t_end - 1e-12) {
    double t_next = std::min({t_end, m.next_imu, m.next_att, m.next_pos});
    // A delayed throttle command switches inside the interval: stop there too.
    if (cfg_.throttle_delay_s > 0)
      for (const auto& h : m.throttle_history) {
        const double ts = h.first + cfg_.throttle_delay_s;
        if (ts > t_ + 1e-12 && ts < t_next) t_next = ts;
      }
    m.freeze_mass(x_(px::fuel), cfg_.cg_offset_m);
    status = m.dp.integrate(rhs, t_, t_next, x_);
    if (status != IntegratorStatus::ok) return status;
    t_ = t_next;
    // Projections: unit quaternion, play within its half-width.
    x_.segment<4>(px::q).normalize();
    if (cfg_.backlash)
      for (int i = 0; i < 3; ++i) {
        const double hw = cfg_.backlash_half_width_rad(i);
        x_(px::play + i) = std::clamp(x_(px::play + i), x_(px::motor + i) - hw, x_(px::motor + i) + hw);
      }
    if (!x_.allFinite()) return IntegratorStatus::non_finite;

    const bool imu_due = t_ >= m.next_imu - 1e-9;
    const bool att_due = t_ >= m.next_att - 1e-9;
    const bool pos_due = t_ >= m.next_pos - 1e-9;
    if (imu_due || att_due || pos_due) {
      const PlantTruth tr = truth();
      // Contact bookkeeping at the sensor rate.
      const double tilt = tilt_from_vertical(tr.q_body_to_ned);
      if (!tr.on_ground && tr.height_m > 0.02) contact_.airborne_once = true;
      if (tr.on_ground && !m.was_on_ground && contact_.airborne_once) {
        ++contact_.touchdowns;
        contact_.touchdown_vertical_speed_m_s = std::max(contact_.touchdown_vertical_speed_m_s, tr.velocity_ned_m_s(2));
      }
      m.was_on_ground = tr.on_ground;
      if (tr.on_ground) {
        contact_.max_tilt_on_ground_rad = std::max(contact_.max_tilt_on_ground_rad, tilt);
        if (tilt > std::atan2(kFootRadius_m, m.model.mass_properties(tr.fuel_kg).cg_body_m(0) - kFootStation_m))
          contact_.tipped_over = true;
      }
      if (imu_due) {
        const double dt = m.dt_imu;
        if (noise && cfg_.gyro_bias_instability) {
          const double a = std::exp(-dt / kBiasCorrelationTime_s);
          const double s = sp.gyro_bias_instability_rad_s * std::sqrt(1 - a * a);
          for (int i = 0; i < 3; ++i) m.bias_gm(i) = a * m.bias_gm(i) + s * m.rng_bias.next();
        }
        SensorSample imu;
        imu.t_s = t_;
        imu.kind = SensorKind::imu;
        const Vec3 w_i = x_.segment<3>(px::omega_i);
        const double sg = sp.gyro_noise_density_rad_s_sqrt_hz * std::sqrt(sp.imu_rate_hz);
        const double sa = sp.accel_noise_density_m_s2_sqrt_hz * std::sqrt(sp.imu_rate_hz);
        for (int i = 0; i < 3; ++i) {
          imu.v[i] = w_i(i) + cfg_.gyro_bias_rad_s(i) + (noise ? m.bias_gm(i) + sg * m.rng_gyro.next() : 0.0);
          imu.v[3 + i] = tr.specific_force_body_m_s2(i) + (noise ? sa * m.rng_accel.next() : 0.0);
        }
        out.push_back(imu);
        SensorSample enc;
        enc.t_s = t_;
        enc.kind = SensorKind::encoder;
        for (int i = 0; i < 3; ++i)
          enc.v[i] = tr.gimbal_rad(i) + (noise ? sp.gimbal_encoder_noise_rad * m.rng_enc.next() : 0.0);
        out.push_back(enc);
        SensorSample lc;
        lc.t_s = t_;
        lc.kind = SensorKind::load_cell;
        lc.v[0] = tr.thrust_total_N / static_cast<double>(m.engines.size()) + (noise ? sp.load_cell_noise_N * m.rng_load.next() : 0.0);
        out.push_back(lc);
        m.next_imu = static_cast<double>(++m.n_imu + 1) * m.dt_imu;
        // Turbulence advances at the IMU rate and is held in between.
        if (m.wind_on) m.wind.step(t_, std::max(0.0, ground_down_m_ - tr.position_ned_m(2)));
        m.dp.restart();
      }
      if (att_due) {
        SensorSample a;
        a.t_s = t_;
        a.kind = SensorKind::attitude;
        Vec4 qm = tr.q_body_to_ned;
        if (noise) {
          const Vec4 dq(1, 0.5 * sp.attitude_noise_rad * m.rng_att.next(), 0.5 * sp.attitude_noise_rad * m.rng_att.next(),
                        0.5 * sp.attitude_noise_rad * m.rng_att.next());
          qm = quat_multiply<double>(qm, dq).normalized();
        }
        if (qm(0) < 0) qm = -qm;
        for (int i = 0; i < 4; ++i) a.v[i] = qm(i);
        out.push_back(a);
        m.next_att = static_cast<double>(++m.n_att + 1) * m.dt_att;
      }
      if (pos_due) {
        SensorSample p;
        p.t_s = t_;
        p.kind = SensorKind::position;
        for (int i = 0; i < 3; ++i) {
          p.v[i] = tr.position_ned_m(i) - m.initial_position_ned(i) + (noise ? sp.position_noise_m * m.rng_pos.next() : 0.0);
          p.v[3 + i] = tr.velocity_ned_m_s(i) + (noise ? sp.velocity_noise_m_s * m.rng_pos.next() : 0.0);
        }
        out.push_back(p);
        m.next_pos = static_cast<double>(++m.n_pos + 1) * m.dt_pos;
      }
    }
  }
  return status;
}

}  // namespace vtvl
