// The high-fidelity plant of paper section 4: the "hardware" every
// simulation flies against.
//
// Rigid body integrated in the rotating ECEF frame: position as an offset
// from the site's ECEF point and velocity relative to the Earth, both in ECEF
// components; J2 gravitation plus the centrifugal term (gravity_ecef) and the
// Coriolis term -2 Omega x v written explicitly; attitude as the quaternion
// body -> site NED (a frame fixed in ECEF) with the body's inertial rate as
// the rotational state (Euler's equation holds for inertial rates).
//
// Actuators: every command passes a first-order filter (command_filter);
// per gimbal axis a servo motor (first order, rate limit), a backlash (play)
// operator, the spring-damper of eq. 10 driving the gimbal inertia (its
// reaction torque acts on the body when servo_reaction_torque is on), and
// the mount compliance through which the thrust axis follows the gimbal. The
// plant's gimbal input is the servo motor command, clamped at the motor's
// travel (vehicle file gimbal.motor.travel_limits_deg).
// Throttle: engine on/off, optional transport delay, eqs. 4-5 above the idle
// throttle, thrust scale and ground effect; a cut engine burns no fuel and its
// thrust spools down (first order). Drag F_i = -1/2 rho CdA_i |v_a| v_a,i at
// the centre of pressure. Ground contact by the landing gear's feet
// (spring-damper, regularised Coulomb friction); after lift-off the ground is
// the landing surface, whose height relative to the take-off pad is a
// configuration value (dispersed per seed by the closed loop). Sensors (IMU,
// attitude, position/velocity, gimbal encoders, load cell, laser altimeter,
// leg contact switches) sampled at their own rates with seeded noise.
//
// Servo reaction torque (../shared/docs/measured-data.md,
// servo_reaction_torque): the gimbal assembly's angular momentum relative to
// the body, h_g = s (J_e dx' sum_k a_x,k + J_f dy' a_y + J_f dz' a_z) with
// a_z = e_z, a_y = R_z(dz) e_y, a_x,k = R_z(dz) R_y(dy) R_inst,k e_y, acts on
// the body as -(dh_g/dt)_body - w x h_g (w the inertial body rate; the
// body-axes derivative has the products of gimbal rates of the turning axes:
// da_y/dt = dz' e_z x a_y, da_x,k/dt = (dz' e_z + dy' a_y) x a_x,k), with the
// servo's actual accelerations. J w + h_g is then conserved in inertial axes
// without external torque. Every engine trims by the same dx about its own
// installed y axis, so the trim term carries sum_k R_inst,k e_y: on the
// paper's two-engine ring (radial y axes at 45 and 225 deg) it is zero and the
// trim reaction cancels; on rings of three or more it cancels as well.
#pragma once
#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "vtvl/earth.hpp"
#include "vtvl/integrators.hpp"
#include "vtvl/model.hpp"
#include "vtvl/scenario.hpp"
#include "vtvl/vehicle.hpp"
#include "vtvl/wind.hpp"

namespace vtvl {

// Which non-idealities are on, with the values in force (measured-data.md:
// an effect listed in the vehicle file overrides the base value).
struct PlantConfig {
  std::string name = "ideal";            // "ideal" | "mismatch" (before effects)
  bool motor_lag = false;                // servo motor first-order lag on
  double motor_time_constant_s = 0.02;   // [s]
  bool motor_rate_limit = false;         // servo motor rate limit on
  bool motor_travel_limit = false;       // the motor command clamped at gimbal.motor.travel_limits_deg (mismatch:
                                         // the ideal plant, the comparison model, has no motor and no clamp)
  double motor_rate_limit_rad_s = 3.49;  // [rad/s]
  bool servo_reaction_torque = false;    // reaction of the gimbal assembly's momentum on the body
  double servo_reaction_inertia_scale = 1;  // scale of h_g (the effect's inertia_scale) [-]
  bool backlash = false;                 // play operator on
  Vec3 backlash_half_width_rad = Vec3::Zero();  // per axis [rad]
  bool compliance = false;               // mount compliance on
  ServoParams compliance_params;         // flex natural frequency and damping
  std::array<ServoParams, 3> servo;      // eq. 10 servo per axis (servo_dynamics overrides)
  double throttle_kc = 20;               // eq. 4 (throttle_dynamics overrides)
  double throttle_ke = 5;                // eq. 5
  double throttle_delay_s = 0;           // transport delay [s]
  double thrust_scale = 1;               // fraction of modelled thrust [-]
  Vec3 cda_body_m2 = Vec3::Zero();       // body drag areas [m^2] (aero_drag overrides)
  Vec3 cg_offset_m = Vec3::Zero();       // true CG minus the model's [m] (cg_offset + Monte Carlo)
  Vec3 gyro_bias_rad_s = Vec3::Zero();   // constant gyro bias [rad/s]
  double ground_effect_gain = 0;         // T (1 + gain exp(-h / scale)) [-]
  double ground_effect_height_m = 1;     // [m]
  Vec2 thrust_misalignment_rad = Vec2::Zero();  // thrust tilt about body y, z at zero gimbal [rad]
  double command_filter_cutoff_hz = 100; // [Hz]
  bool wind = true;                      // wind on (scenario's WindParams)
  bool sensor_noise = true;              // noise and bias instability on
  bool gyro_bias_instability = true;     // Gauss-Markov bias wander on
  bool earth_rotation = true;            // Coriolis/centrifugal and Earth rate on (false: flat, non-rotating)
  bool j2 = true;                        // J2 gravitation (false: point mass)
  bool flat_earth = false;               // constant gravity along site down (tests)
  double flat_earth_gravity_m_s2 = 0;    // its magnitude; 0 = |gravity_ecef| at the site
  bool ground = true;                    // ground contact on
  bool gravity = true;                   // gravitation on (false: free floating, for tests)
  double landing_surface_height_m = 0;   // landing surface above the take-off pad, in force after lift-off [m]
  double rtol = 1e-4;                    // DP54 relative tolerance
  double atol = 1e-7;                    // DP54 absolute tolerance
};

// The plant configuration by name ("ideal" | "mismatch") with the vehicle
// file's effects applied on top. Throws InputError on an unknown name.
PlantConfig make_plant_config(const VehicleParams& v, const std::string& name);

// Layout of the plant state vector.
namespace px {
constexpr int q = 0;            // quaternion body -> site NED (4)
constexpr int omega_i = 4;      // body inertial rate, body axes [rad/s] (3)
constexpr int dr = 7;           // ECEF position minus the site's ECEF point [m] (3)
constexpr int v = 10;           // velocity relative to the Earth, ECEF axes [m/s] (3)
constexpr int cmd = 13;         // filtered commands: gimbal x, y, z, throttle (4)
constexpr int motor = 17;       // servo motor angles [rad] (3)
constexpr int play = 20;        // gimbal-side angle of the backlash [rad] (3)
constexpr int gimbal = 23;      // gimbal angles [rad] (3)
constexpr int gimbal_rate = 26; // gimbal rates [rad/s] (3)
constexpr int flex = 29;        // thrust-axis angles after mount compliance [rad] (3)
constexpr int flex_rate = 32;   // their rates [rad/s] (3)
constexpr int throttle = 35;    // throttle state xi [-]
constexpr int throttle_rate = 36;  // its rate
constexpr int fuel = 37;        // fuel mass [kg]
constexpr int n = 38;
}  // namespace px

// What the plant takes: the servo motor commands, the throttle ratio and the
// engine switch.
struct PlantCommand {
  Input u = Input::Zero();  // motor commands gimbal x, y, z [rad], throttle ratio [-]
  bool engine_on = true;    // false: engines cut (no fuel flow, thrust spools down)
};

enum class SensorKind : int { imu = 0, attitude = 1, position = 2, encoder = 3, load_cell = 4, altimeter = 5,
                              leg_contact = 6 };
constexpr int kSensorKinds = 7;

// One sensor sample: time and up to seven values.
struct SensorSample {
  double t_s = 0;                 // sample instant [s]
  SensorKind kind = SensorKind::imu;
  double v[7] = {0, 0, 0, 0, 0, 0, 0};  // imu: gyro xyz [rad/s], accel xyz [m/s^2]; attitude: qw..qz;
                                        // position: pos ned [m], vel ned [m/s]; encoder: gimbal xyz [rad];
                                        // load_cell: thrust of engine 0 [N];
                                        // altimeter: height above ground [m], valid (1), below its shortest
                                        //   range (-1) or beyond its longest / no ground in view (0);
                                        // leg_contact: any switch closed (0/1), bit mask of closed switches
};

// The true state in the controller's terms (local NED, rates relative to NED).
struct PlantTruth {
  double t_s = 0;
  Vec4 q_body_to_ned{1, 0, 0, 0};   // [-]
  Vec3 omega_body_rad_s = Vec3::Zero();            // relative to the local NED frame [rad/s]
  Vec3 position_ned_m = Vec3::Zero();              // CG relative to the start [m]
  Vec3 velocity_ned_m_s = Vec3::Zero();            // relative to the Earth [m/s]
  Vec3 gimbal_rad = Vec3::Zero();                  // gimbal side of the backlash [rad]
  Vec3 gimbal_rate_rad_s = Vec3::Zero();           // [rad/s]
  Vec3 thrust_axis_rad = Vec3::Zero();             // after mount compliance [rad]
  double throttle_state = 0;        // xi [-]
  double throttle_state_rate = 0;   // [1/s]
  double thrust_total_N = 0;        // all engines [N]
  double fuel_kg = 0;               // [kg]
  Vec3 wind_ned_m_s = Vec3::Zero();                // wind at the vehicle [m/s]
  Vec3 specific_force_body_m_s2 = Vec3::Zero();    // non-gravitational acceleration, body [m/s^2]
  double height_m = 0;              // of the lowest foot above ground [m]
  bool on_ground = false;           // any foot in contact
  bool engine_on = true;            // the engine switch in force
  double foot_load_N = 0;           // sum of the feet's normal forces [N]
  std::array<double, kMaxFeet> foot_normal_N{};  // normal force per foot [N]
};

// Forces and moments of the right-hand side at one state (plant/plant_parts.hpp: its parts).
struct PlantForces {
  std::array<double, kMaxFeet> foot_normal_N{};  // normal force per foot [N]
  Vec3 force_body = Vec3::Zero();       // thrust + drag, body [N]
  Vec3 moment_body = Vec3::Zero();      // about the true CG, body [N m] (thrust, servo reaction, drag, contact)
  Vec3 contact_ned = Vec3::Zero();      // ground reaction, NED [N]
  Vec3 contact_moment_body = Vec3::Zero();  // its moment about the CG, body [N m]
  double thrust_each = 0;               // [N]
  double fuel_flow = 0;                 // [kg/s]
  bool contact = false;                 // any foot loaded
  double height = 0;                    // lowest foot above ground [m]
  // The rigid body at this state (filled by forces_at): the inertial rate's
  // derivative J^-1 (M - w x J w) with J of the state's fuel, the specific
  // force (F + contact) / m in body axes, and the servo reaction's parts
  // (zero when it is off): h_g and its body-axes rate, so that the torque
  // -(dh_g/dt)_body - w x h_g can be integrated exactly.
  Vec3 angular_acceleration_body = Vec3::Zero();   // [rad/s^2]
  Vec3 specific_force_body = Vec3::Zero();         // [m/s^2]
  Vec3 servo_reaction_momentum_body = Vec3::Zero();       // h_g [N m s]
  Vec3 servo_reaction_momentum_rate_body = Vec3::Zero();  // (dh_g/dt)_body [N m]
  double mass_kg = 0;                   // [kg]
  Mat3 inertia_kgm2 = Mat3::Zero();     // about the true CG, body [kg m^2]
};

// The noise-free readings the plant's sensors would give at a state: the
// IMU (gyro with the configured fixed bias, no wander; accelerometer: the
// specific force of thrust, drag and ground reaction), the gimbal encoder,
// the load cell (thrust per engine), attitude, position (from the initial
// one) and velocity, the altimeter (as its sample's reading and flag) and
// each leg switch's undebounced state (the foot's load above the threshold).
struct PlantSensorReadings {
  Vec3 gyro_rad_s = Vec3::Zero();
  Vec3 accel_m_s2 = Vec3::Zero();
  Vec3 encoder_rad = Vec3::Zero();
  double load_cell_N = 0;
  Vec4 attitude = Vec4(1, 0, 0, 0);
  Vec3 position_m = Vec3::Zero();
  Vec3 velocity_m_s = Vec3::Zero();
  double altimeter_m = 0;
  int altimeter_flag = 0;  // 1 valid, -1 too close, 0 too far
  std::array<bool, kMaxFeet> leg_switch_raw{};
  std::array<double, kMaxFeet> foot_normal_N{};
};

// Landing record kept by the plant.
struct ContactRecord {
  bool airborne_once = false;            // left the ground at least once
  int touchdowns = 0;                    // airborne -> contact transitions
  double touchdown_vertical_speed_m_s = 0;  // largest down speed at a touchdown [m/s]
  double max_tilt_on_ground_rad = 0;     // largest tilt while in contact [rad]
  bool tipped_over = false;              // tilt on the ground beyond the feet's tip angle
  bool has_first_touchdown = false;      // first_touchdown holds the first contact after lift-off
  PlantTruth first_touchdown;            // the truth at that contact (sensor-rate resolution)
};

class Plant {
 public:
  // `mp_model` are the model's mass properties source; `seed` drives wind,
  // sensor noise and bias wander.
  Plant(const VehicleParams& vehicle, const ScenarioParams& scenario, const PlantConfig& config, std::uint64_t seed);
  ~Plant();
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  // Starts at rest on the ground at the scenario's initial state (and the
  // initial fuel); the throttle at hover trim when the scenario says so.
  void reset(std::uint64_t seed);
  // Advances to t_end under the command (held: zero-order hold), appending
  // sensor samples due in (t, t_end] to `out` (not cleared).
  IntegratorStatus step(double t_end, const PlantCommand& c, std::vector<SensorSample>& out);
  // The same with the engine switch left as it is.
  IntegratorStatus step(double t_end, const Input& u, std::vector<SensorSample>& out);

  double time_s() const { return t_; }
  const VecX& state() const { return x_; }
  PlantTruth truth() const;
  const ContactRecord& contact() const { return contact_; }
  const PlantConfig& config() const { return cfg_; }
  const LocalFrame& frame() const { return frame_; }
  double ground_down_m() const { return ground_down_m_; }  // ground in force, NED down of the site [m]
  bool landing_surface_active() const { return landing_surface_active_; }
  // Tilt at which the CG passes over the nearest edge of the feet's polygon [rad].
  double tip_angle_rad() const;
  const IntegratorStats& integrator_stats() const;
  // Mass properties of the real vehicle now (CG offset included).
  MassProperties mass_properties() const;
  // The right-hand side's forces and moments at the plant state `x` (px
  // layout) with this wind, engine switch and the ground in force now; the
  // mass properties those of x's fuel (CG offset included).
  PlantForces forces_at(const VecX& x, const Vec3& wind_ned_m_s, bool engine_on) const;
  // The sensors' noise-free readings at x (the same sensor models as step()'s samples).
  PlantSensorReadings sensors_at(const VecX& x, const Vec3& wind_ned_m_s, bool engine_on) const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  VecX x_;
  double t_ = 0;
  PlantConfig cfg_;
  LocalFrame frame_;
  double ground_down_m_ = 0;
  double takeoff_ground_down_m_ = 0;
  bool landing_surface_active_ = false;
  ContactRecord contact_;
};

}  // namespace vtvl
