// The high-fidelity plant: right-hand side, stepping with sensor events,
// ground contact. See vtvl/plant.hpp for the model.
#include "vtvl/plant.hpp"

#include "plant/plant_parts.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "vtvl/atmosphere.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/quaternion.hpp"
#include "vtvl/seeds.hpp"
#include "vtvl/throttle_map.hpp"

namespace vtvl {

namespace {

constexpr double kBiasCorrelationTime_s = 100.0;  // Gauss-Markov bias wander (assumed)
constexpr double kLiftoffClearance_m = 0.02;      // feet clear of both surfaces: airborne [m]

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
  plant_parts::Feet feet;            // landing gear feet (vehicle file)
  plant_parts::EcefFrame ecef;       // the site and the Earth's rate, for the translational motion
  double feet_station_m = 0;         // mean body-x station of the feet [m]
  double tip_edge_m = 0;             // distance from the CG line to the nearest polygon edge [m]
  bool engine_on = true;             // engine switch held over the step
  Vec3 trim_axis_sum = Vec3::Zero(); // sum_k R_inst,k e_y (zero on a symmetric ring)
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
  double next_imu = 0, next_att = 0, next_pos = 0, next_alt = 0, next_leg = 0;  // next sample instants [s]
  long n_imu = 0, n_att = 0, n_pos = 0, n_alt = 0, n_leg = 0;  // samples taken (instants are counts x periods)
  bool was_on_ground = true;
  double dt_imu = 0.005, dt_att = 0.02, dt_pos = 0.1, dt_alt = 0.02, dt_leg = 0.005;
  NormalSource rng_alt;
  double altimeter_zero_m = 0;                // the altimeter mount's height above the feet's plane [m]
  std::array<bool, kMaxFeet> leg_switch{};    // debounced switch states
  std::array<double, kMaxFeet> leg_pending{}; // since when the raw state differs (-1: it does not) [s]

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

using Forces = PlantForces;

}  // namespace

// The servo reaction of plant.hpp: h_g and its body-axes rate from the
// gimbal angles, rates and the servo's accelerations `acc` (eq. 10).
struct ServoReaction {
  Vec3 h = Vec3::Zero();      // h_g [N m s]
  Vec3 h_dot = Vec3::Zero();  // (dh_g/dt)_body [N m]
};
static ServoReaction servo_reaction(const Plant::Impl& m, const PlantConfig& cfg, const VecX& x, const Vec3& acc) {
  const double s = cfg.servo_reaction_inertia_scale;
  const double Jf = m.gimbal_frame_inertia, Je = m.vehicle.engine_inertia_own_yy_kgm2;
  const double dz = x(px::gimbal + 2), dy = x(px::gimbal + 1);
  const Vec3 rate = x.segment<3>(px::gimbal_rate);
  const Mat3 Rz = rot_z(dz);
  const Vec3 a_z = Vec3::UnitZ();
  const Vec3 a_y = Rz * Vec3::UnitY();
  const Vec3 a_x = Rz * (rot_y(dy) * m.trim_axis_sum);  // sum over the engines of a_x,k
  const Vec3 w_frame = rate(2) * a_z + rate(1) * a_y;     // the frame's rate relative to the body
  ServoReaction r;
  r.h = s * (Je * rate(0) * a_x + Jf * rate(1) * a_y + Jf * rate(2) * a_z);
  r.h_dot = s * (Je * (acc(0) * a_x + rate(0) * w_frame.cross(a_x)) +
                 Jf * (acc(1) * a_y + rate(1) * rate(2) * a_z.cross(a_y)) + Jf * acc(2) * a_z);
  return r;
}

// The servo reaction torque of plant.hpp: -(dh_g/dt)_body - w x h_g (w_i the inertial body rate).
static Vec3 servo_reaction_torque(const Plant::Impl& m, const PlantConfig& cfg, const VecX& x, const Vec3& acc,
                                  const Vec3& w_i) {
  const ServoReaction r = servo_reaction(m, cfg, x, acc);
  return -r.h_dot - w_i.cross(r.h);
}

// The right-hand side: the parts of plant/plant_parts.hpp composed. The
// held command is m.u_held (the throttle through its transport delay).
// What forces_at gives in place of the plant's own: mass properties, wind, engine switch.
struct RhsOverrides {
  const MassProperties* mp = nullptr;
  const Vec3* wind = nullptr;
  const bool* engine_on = nullptr;
};

static void plant_rhs(const Plant::Impl& m, const PlantConfig& cfg, double ground_down, double t, const VecX& x,
                      VecX& dx, Forces* out_forces, Vec3* out_wind, const RhsOverrides& ov = {}) {
  namespace pp = plant_parts;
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
  const MassProperties& mp = ov.mp ? *ov.mp : m.mp_tick;
  const bool engine_on = ov.engine_on ? *ov.engine_on : m.engine_on;

  dx.setZero();
  const Input u_in = pp::actuator_input(veh, cfg, m.u_held, m.delayed_throttle(t, cfg.throttle_delay_s), engine_on);
  const Vec3 gimbal_acc = pp::actuator_derivatives(cfg, u_in, x, dx);
  const double sigma = pp::throttle_derivatives(cfg, veh.spool_down_time_constant_s, engine_on, x, dx);

  Forces fr;
  fr.height = pp::feet_height(m.feet, p_ned, R, mp.cg_body_m, ground_down);
  const pp::Propulsion prop = pp::propulsion(cfg, veh, m.engines, m.R_misalignment, sigma, fuel, engine_on,
                                             fr.height, pp::thrust_axis_angles(cfg, x), mp.cg_body_m);
  fr.thrust_each = prop.thrust_each;
  fr.fuel_flow = prop.fuel_flow;
  fr.moment_body = prop.moment_body;
  if (cfg.servo_reaction_torque) fr.moment_body += servo_reaction_torque(m, cfg, x, gimbal_acc, w_i);

  // Wind and drag (air-relative velocity, centre of pressure).
  Vec3 wind = Vec3::Zero();
  if (ov.wind) wind = *ov.wind;
  else if (m.wind_on) wind = m.wind.evaluate(t, std::max(0.0, ground_down - p_ned(2))).wind_ned_m_s;
  if (out_wind) *out_wind = wind;
  const pp::BodyDrag drag = pp::body_drag(m.air_density, cfg.cda_body_m2, R.transpose() * (v_ned - wind),
                                          veh.center_of_pressure_body_m - mp.cg_body_m);
  fr.force_body = prop.force_body + drag.force_body;
  fr.moment_body += drag.moment_body;

  if (cfg.ground) {
    const pp::Contact c = pp::ground_contact(m.feet, p_ned, v_ned, R, w_rel, mp.cg_body_m, ground_down);
    fr.foot_normal_N = c.foot_normal_N;
    fr.contact = c.contact;
    fr.contact_ned = c.force_ned;
    fr.contact_moment_body = c.moment_body;
  }
  fr.moment_body += fr.contact_moment_body;

  // Translation in the rotating ECEF frame.
  dx.segment<3>(px::dr) = v_ecef;
  dx.segment<3>(px::v) = pp::ecef_acceleration(cfg, m.ecef, dr, v_ecef, R * fr.force_body + fr.contact_ned, mp.mass_kg);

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
    m.trim_axis_sum += m.engine_y_axes.back();
  }
  m.R_misalignment = rot_z(config.thrust_misalignment_rad(1)) * rot_y(config.thrust_misalignment_rad(0));
  m.gimbal_frame_inertia = vtvl::gimbal_frame_inertia(vehicle);
  const LandingGear& gear = vehicle.landing_gear;
  m.feet = plant_parts::feet_of(gear);
  m.feet_station_m = 0;
  for (const Vec3& f : m.feet.body_m) m.feet_station_m += f(0) / static_cast<double>(m.feet.body_m.size());
  {
    // Support polygon in the body y-z plane: the feet ordered by angle; the
    // CG line's distance to its nearest edge (negative: outside the polygon).
    const MassProperties mp0 = m.model.mass_properties(vehicle.fuel_initial_kg);
    const Vec2 c(mp0.cg_body_m(1) + config.cg_offset_m(1), mp0.cg_body_m(2) + config.cg_offset_m(2));
    std::vector<Vec2> f;
    for (const Vec3& p : m.feet.body_m) f.emplace_back(p(1), p(2));
    std::sort(f.begin(), f.end(), [](const Vec2& a, const Vec2& b) { return std::atan2(a(1), a(0)) < std::atan2(b(1), b(0)); });
    double d = 1e9;
    for (size_t k = 0; k < f.size(); ++k) {
      const Vec2 a = f[k], b = f[(k + 1) % f.size()];
      const Vec2 e = (b - a).normalized();
      d = std::min(d, e(0) * (c(1) - a(1)) - e(1) * (c(0) - a(0)));  // > 0 inside (counter-clockwise order)
    }
    m.tip_edge_m = d;
  }
  m.altimeter_zero_m = vehicle.sensors.altimeter_position_body_m(0) - m.feet_station_m;
  m.air_density = isa_density_kg_m3(vehicle.site.altitude_m);
  m.flat_g = config.flat_earth_gravity_m_s2 > 0 ? config.flat_earth_gravity_m_s2 : gravity_ecef(m.site_ecef).norm();
  m.ecef = plant_parts::EcefFrame{m.site_ecef, m.R_ned_to_ecef, m.earth_rate_ecef, m.flat_g};
  m.wind_on = config.wind && scenario.wind.enabled;
  m.dt_imu = 1.0 / vehicle.sensors.imu_rate_hz;
  m.dt_att = 1.0 / vehicle.sensors.attitude_rate_hz;
  m.dt_pos = 1.0 / vehicle.sensors.position_rate_hz;
  m.dt_alt = 1.0 / vehicle.sensors.altimeter_rate_hz;
  m.dt_leg = 1.0 / vehicle.sensors.leg_switch_rate_hz;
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
  for (const Vec3& f : m.feet.body_m) low = std::max(low, (is.position_ned_m + R * (f - mp.cg_body_m))(2));
  ground_down_m_ = low;
  takeoff_ground_down_m_ = low;
  landing_surface_active_ = false;
  m.engine_on = true;
  for (int i = 0; i < 3; ++i) {
    for (int blk : {px::cmd, px::motor, px::play, px::gimbal, px::flex}) x_(blk + i) = is.gimbal_rad(i);
  }
  // Throttle at hover trim of the real thrust (scale included) unless given.
  const double weight = mp.mass_kg * m.flat_g;
  const double sigma_trim = weight / (m.engines.size() * m.vehicle.thrust_max_each_N * cfg_.thrust_scale);
  const double sigma0 = is.throttle_hover_trim ? std::min(1.0, sigma_trim)
                                               : effective_throttle(cfg_.throttle_ke, is.throttle_state);
  x_(px::throttle) = throttle_state_for(cfg_.throttle_ke, sigma0);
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
  m.rng_alt.reset(split_seed(seed, 8));
  m.bias_gm.setZero();
  m.n_imu = m.n_att = m.n_pos = m.n_alt = m.n_leg = 0;
  m.next_imu = m.dt_imu;
  m.next_att = m.dt_att;
  m.next_pos = m.dt_pos;
  m.next_alt = m.dt_alt;
  m.next_leg = m.dt_leg;
  m.was_on_ground = true;
  m.dp.restart();
  m.freeze_mass(x_(px::fuel), cfg_.cg_offset_m);
  // Leg switches start in the state the initial contact forces give.
  {
    VecX dx(px::n);
    Forces fr;
    plant_rhs(m, cfg_, ground_down_m_, 0.0, x_, dx, &fr, nullptr);
    for (size_t k = 0; k < m.feet.body_m.size(); ++k) {
      m.leg_switch[k] = fr.foot_normal_N[k] > m.vehicle.sensors.leg_switch_force_threshold_N;
      m.leg_pending[k] = -1;
    }
  }
}

double Plant::tip_angle_rad() const {
  const MassProperties& mp = impl_->mp_tick;
  return std::atan2(impl_->tip_edge_m, mp.cg_body_m(0) - impl_->feet_station_m);
}


namespace {
// The altimeter sample's reading: the range (plus noise) less the mount's
// height above the feet's plane; out of range, the nearer range limit.
double altimeter_reading(const SensorParams& sp, const plant_parts::AltimeterRange& ar, double zero_m, double noise_m) {
  return (ar.flag == 1 ? ar.range_m + noise_m : std::clamp(ar.range_m, sp.altimeter_range_min_m, sp.altimeter_range_max_m)) -
         zero_m;
}
}  // namespace

PlantSensorReadings Plant::sensors_at(const VecX& x, const Vec3& wind_ned_m_s, bool engine_on) const {
  const Impl& m = *impl_;
  const PlantForces f = forces_at(x, wind_ned_m_s, engine_on);
  MassProperties mp = m.model.mass_properties(x(px::fuel));
  mp.cg_body_m += cfg_.cg_offset_m;
  const Vec4 q = x.segment<4>(px::q).normalized();
  const Mat3 R = quat_to_rotation<double>(q);
  PlantSensorReadings r;
  r.gyro_rad_s = Vec3(x.segment<3>(px::omega_i)) + cfg_.gyro_bias_rad_s;
  r.accel_m_s2 = (f.force_body + R.transpose() * f.contact_ned) / mp.mass_kg;
  r.encoder_rad = x.segment<3>(px::gimbal);
  r.load_cell_N = f.thrust_each;
  r.attitude = q(0) < 0 ? Vec4(-q) : q;
  const Vec3 p_ned = m.R_ecef_to_ned * Vec3(x.segment<3>(px::dr));
  r.position_m = p_ned - m.initial_position_ned;
  r.velocity_m_s = m.R_ecef_to_ned * Vec3(x.segment<3>(px::v));
  const plant_parts::AltimeterRange ar = plant_parts::altimeter_range(m.vehicle.sensors, R, p_ned, mp.cg_body_m, ground_down_m_);
  r.altimeter_m = altimeter_reading(m.vehicle.sensors, ar, m.altimeter_zero_m, 0.0);
  r.altimeter_flag = ar.flag;
  for (size_t k = 0; k < m.feet.body_m.size(); ++k)
    r.leg_switch_raw[k] = f.foot_normal_N[k] > m.vehicle.sensors.leg_switch_force_threshold_N;
  r.foot_normal_N = f.foot_normal_N;
  return r;
}

PlantForces Plant::forces_at(const VecX& x, const Vec3& wind_ned_m_s, bool engine_on) const {
  if (x.size() != px::n) throw std::invalid_argument("Plant::forces_at: the state needs px::n entries");
  MassProperties mp = impl_->model.mass_properties(x(px::fuel));
  mp.cg_body_m += cfg_.cg_offset_m;
  VecX dx(px::n);
  Forces fr;
  plant_rhs(*impl_, cfg_, ground_down_m_, t_, x, dx, &fr, nullptr, RhsOverrides{&mp, &wind_ned_m_s, &engine_on});
  // The rigid body with the mass properties of x's fuel (the plant's own step freezes them per tick).
  const Vec3 w_i = x.segment<3>(px::omega_i);
  const Mat3& J = mp.inertia_kgm2;
  fr.angular_acceleration_body = J.inverse() * (fr.moment_body - w_i.cross(J * w_i));
  const Mat3 R = quat_to_rotation<double>(Vec4(x.segment<4>(px::q).normalized()));
  fr.specific_force_body = (fr.force_body + R.transpose() * fr.contact_ned) / mp.mass_kg;
  fr.mass_kg = mp.mass_kg;
  fr.inertia_kgm2 = J;
  if (cfg_.servo_reaction_torque) {
    VecX dxa = VecX::Zero(px::n);
    const Vec3 acc = plant_parts::actuator_derivatives(
        cfg_, plant_parts::actuator_input(impl_->vehicle, cfg_, impl_->u_held, 0.0, engine_on), x, dxa);
    const ServoReaction r = servo_reaction(*impl_, cfg_, x, acc);
    fr.servo_reaction_momentum_body = r.h;
    fr.servo_reaction_momentum_rate_body = r.h_dot;
  }
  return fr;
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
  tr.engine_on = m.engine_on;
  tr.foot_normal_N = fr.foot_normal_N;
  for (size_t k = 0; k < m.feet.body_m.size(); ++k) tr.foot_load_N += fr.foot_normal_N[k];
  return tr;
}

IntegratorStatus Plant::step(double t_end, const Input& u, std::vector<SensorSample>& out) {
  return step(t_end, PlantCommand{u, impl_->engine_on}, out);
}

IntegratorStatus Plant::step(double t_end, const PlantCommand& c, std::vector<SensorSample>& out) {
  Impl& m = *impl_;
  const Input& u = c.u;
  if (!(t_end > t_)) return IntegratorStatus::ok;
  if (!u.allFinite()) throw std::invalid_argument("Plant::step: non-finite command");
  m.u_held = u;
  m.engine_on = c.engine_on;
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
    double t_next = std::min({t_end, m.next_imu, m.next_att, m.next_pos, m.next_alt, m.next_leg});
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
    const bool alt_due = t_ >= m.next_alt - 1e-9;
    const bool leg_due = t_ >= m.next_leg - 1e-9;
    if (imu_due || att_due || pos_due || alt_due || leg_due) {
      const PlantTruth tr = truth();
      // Contact bookkeeping at the sensor rate.
      const double tilt = tilt_from_vertical(tr.q_body_to_ned);
      if (!tr.on_ground && tr.height_m > kLiftoffClearance_m) contact_.airborne_once = true;
      // Clear of the pad and of the landing surface: from now on the ground is the landing surface.
      if (!landing_surface_active_ && !tr.on_ground &&
          tr.height_m > std::max(0.0, cfg_.landing_surface_height_m) + kLiftoffClearance_m) {
        landing_surface_active_ = true;
        ground_down_m_ = takeoff_ground_down_m_ - cfg_.landing_surface_height_m;
        m.dp.restart();
      }
      if (tr.on_ground && !m.was_on_ground && contact_.airborne_once) {
        ++contact_.touchdowns;
        if (!contact_.has_first_touchdown) {
          contact_.has_first_touchdown = true;
          contact_.first_touchdown = tr;
        }
        contact_.touchdown_vertical_speed_m_s = std::max(contact_.touchdown_vertical_speed_m_s, tr.velocity_ned_m_s(2));
      }
      m.was_on_ground = tr.on_ground;
      if (tr.on_ground) {
        contact_.max_tilt_on_ground_rad = std::max(contact_.max_tilt_on_ground_rad, tilt);
        if (tilt > tip_angle_rad()) contact_.tipped_over = true;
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
      if (alt_due) {
        // Slant range along the boresight (body -x) to the flat ground below.
        const Mat3 R = quat_to_rotation<double>(tr.q_body_to_ned);
        const plant_parts::AltimeterRange ar =
            plant_parts::altimeter_range(sp, R, tr.position_ned_m, m.mp_tick.cg_body_m, ground_down_m_);
        SensorSample a;
        a.t_s = t_;
        a.kind = SensorKind::altimeter;
        const double noise_alt = noise ? sp.altimeter_noise_m * m.rng_alt.next() : 0.0;
        a.v[0] = altimeter_reading(sp, ar, m.altimeter_zero_m, noise_alt);
        a.v[1] = ar.flag;
        out.push_back(a);
        m.next_alt = static_cast<double>(++m.n_alt + 1) * m.dt_alt;
      }
      if (leg_due) {  // the feet's loads of this instant's truth (no second right-hand side)
        SensorSample l;
        l.t_s = t_;
        l.kind = SensorKind::leg_contact;
        int mask = 0;
        for (size_t k = 0; k < m.feet.body_m.size(); ++k) {
          const bool raw = tr.foot_normal_N[k] > sp.leg_switch_force_threshold_N;
          if (raw == m.leg_switch[k]) {
            m.leg_pending[k] = -1;
          } else {
            if (m.leg_pending[k] < 0) m.leg_pending[k] = t_;
            if (t_ - m.leg_pending[k] >= sp.leg_switch_debounce_s - 1e-9) {
              m.leg_switch[k] = raw;
              m.leg_pending[k] = -1;
            }
          }
          if (m.leg_switch[k]) mask |= 1 << k;
        }
        l.v[0] = mask != 0 ? 1.0 : 0.0;
        l.v[1] = static_cast<double>(mask);
        out.push_back(l);
        m.next_leg = static_cast<double>(++m.n_leg + 1) * m.dt_leg;
      }
    }
  }
  return status;
}

}  // namespace vtvl
