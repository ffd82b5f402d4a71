// The vehicle file (format of jobs/paper/vehicle.json, schema vtvl.vehicle/1)
// as a validated struct, and its loader. All angles in radians here; the file
// keeps degrees only in keys ending in _deg.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "vtvl/types.hpp"

namespace vtvl {

struct ServoParams {
  double natural_freq_hz = 10.0;  // undamped natural frequency [Hz]
  double damping_ratio = 0.7;     // damping ratio zeta [-]
};

struct FuelTank {
  std::string name;         // tank label
  Vec3 position_body_m;     // point-mass position in body axes [m]
  double fraction = 1.0;    // share of the initial fuel [-]
};

enum class FuelDrain {
  proportional,  // every tank drains in proportion to its initial share
  sequential,    // tanks drain one after another in listed order
};

struct EngineMount {
  Vec3 position_body_m = Vec3::Zero();     // thrust application point in body axes [m]
  Vec3 install_euler_rad = Vec3::Zero();   // installation (roll, pitch, yaw): R_z R_y R_x [rad]
};

struct RingLayout {
  double radius_m = 0.125;               // ring radius about body +x [m]
  double axial_position_body_m = 0.01;   // body-x station of the ring [m]
  double first_angle_rad = kPi / 4;      // angle of engine 0 from body +y toward +z [rad]
};

// The measured dry totals (Table 2), kept as a check on the component model.
struct DryTotals {
  double mass_kg = 0;        // dry mass with engines [kg]
  Vec3 cg_body_m;            // dry CG [m]
  Vec3 inertia_diag_kgm2;    // dry inertia about the dry CG, diagonal [kg m^2]
};

// The landing gear: feet as spring-damper contacts with regularised Coulomb
// friction (vehicle file `landing_gear`, assumed values).
struct LandingGear {
  std::vector<Vec3> feet_body_m;        // foot contact points in body axes [m] (3..8)
  double stiffness_N_m = 5680;          // normal stiffness per foot [N/m]
  double damping_N_s_m = 97;            // normal damping per foot [N s/m]
  double friction_coefficient = 0.6;    // Coulomb friction coefficient [-]
  double friction_slip_speed_m_s = 0.01;  // regularisation speed of the friction [m/s]
};
constexpr int kMaxFeet = 8;

struct GroundEffectParams {
  double gain = 0;            // thrust gain at zero height [-]
  double height_scale_m = 1;  // e-folding height [m]
};

// Effects of ../shared/docs/measured-data.md; a set value switches it on and
// overrides the base quantity of the same name.
struct Effects {
  std::optional<Vec3> gimbal_backlash_half_width_rad;  // per axis x, y, z [rad]
  std::optional<ServoParams> mount_compliance;          // thrust-axis flex
  std::optional<double> gimbal_rate_limit_rad_s;        // servo motor rate limit [rad/s]
  std::optional<ServoParams> servo_dynamics;            // true servo bandwidth, all axes
  std::optional<double> throttle_delay_s;               // transport delay [s]
  std::optional<Vec2> throttle_dynamics;                // (kc, ke) of eqs. 4-5
  std::optional<double> thrust_scale;                   // fraction of modelled thrust [-]
  std::optional<Vec3> aero_drag_cda_body_m2;            // body drag areas [m^2]
  std::optional<Vec3> cg_offset_m;                      // CG displacement [m]
  std::optional<Vec3> gyro_bias_rad_s;                  // constant gyro bias [rad/s]
  std::optional<GroundEffectParams> ground_effect;      // T (1 + gain exp(-h/scale))
  std::optional<Vec2> thrust_misalignment_rad;          // tilt about body y, z [rad]
  std::optional<double> servo_reaction_inertia_scale;   // servo_reaction_torque: h_g scale [-]
  bool any() const;
};

struct SensorParams {
  double imu_rate_hz = 200;                          // IMU sample rate [Hz]
  double gyro_noise_density_rad_s_sqrt_hz = 8.7e-5;  // gyro white noise [rad/s/sqrt(Hz)]
  double gyro_bias_instability_rad_s = 8.7e-5;       // gyro bias random walk scale [rad/s]
  double accel_noise_density_m_s2_sqrt_hz = 2e-3;    // accelerometer white noise [m/s^2/sqrt(Hz)]
  double attitude_rate_hz = 50;                      // attitude output rate [Hz]
  double attitude_noise_rad = deg2rad(0.5);          // attitude noise per axis [rad]
  double position_rate_hz = 10;                      // position/velocity rate [Hz]
  double position_noise_m = 0.02;                    // position noise [m]
  double velocity_noise_m_s = 0.05;                  // velocity noise [m/s]
  double gimbal_encoder_noise_rad = deg2rad(0.05);   // encoder noise [rad]
  double load_cell_noise_N = 0.2;                    // load cell noise [N]
  // Laser altimeter: slant range along its boresight (body -x) from its
  // mounting point, less the mount's height above the feet's plane, so it
  // reads 0 standing level on flat ground; out of range -> no valid sample.
  double altimeter_rate_hz = 50;                     // [Hz]
  double altimeter_noise_m = 0.02;                   // 1 sigma [m]
  double altimeter_range_min_m = 0.05;               // shortest range it measures [m]
  double altimeter_range_max_m = 40;                 // longest range [m]
  Vec3 altimeter_position_body_m{0.15, 0, 0};        // mounting point [m]
  // Leg contact switches, one per foot: closed while the foot's normal force
  // exceeds the threshold; a change is reported once it has held debounce_s.
  double leg_switch_rate_hz = 200;                   // sample rate [Hz]
  double leg_switch_force_threshold_N = 2.0;         // [N]
  double leg_switch_debounce_s = 0.02;               // [s]
};

struct Site {
  double latitude_rad = 0;   // geodetic latitude [rad]
  double longitude_rad = 0;  // longitude [rad]
  double altitude_m = 0;     // height above the WGS-84 ellipsoid of the ground [m]
};

struct VehicleParams {
  std::string name;                       // vehicle label
  std::optional<DryTotals> dry;           // measured dry totals, checked when present

  double structure_mass_kg = 0;           // structure without engines and fuel [kg]
  Vec3 structure_cg_body_m;               // its CG [m]
  Mat3 structure_inertia_kgm2;            // its inertia about its own CG [kg m^2]

  double fuel_initial_kg = 0;             // fuel at start [kg]
  double fuel_reserve_kg = 0;             // fuel that must remain [kg]
  FuelDrain fuel_drain = FuelDrain::proportional;
  std::vector<FuelTank> tanks;            // at least one

  int engine_count = 2;                   // n_j
  double thrust_max_each_N = 26;          // T_max per engine [N]
  double engine_mass_each_kg = 0.45;      // point mass at the mount [kg]
  double engine_inertia_own_yy_kgm2 = 0;  // J_jyy, trim servo inertia (eq. 10) [kg m^2]
  double throttle_kc = 20;                // eq. 4 [-]
  double throttle_ke = 5;                 // eq. 5 [-]
  double fuel_idle_kg_s = 0;              // per-engine idle flow [kg/s]
  double fuel_per_thrust_kg_per_N_s = 0;  // per-engine flow per newton [kg/(N s)]
  double idle_throttle = 0.05;            // lowest throttle ratio of a running engine [-]
  double spool_down_time_constant_s = 0.5;  // thrust decay after the engine is cut [s]
  RingLayout layout;                      // rule for counts other than the listed mounts
  std::vector<EngineMount> mounts;        // listed mounts (may be empty)

  double gimbal_frame_inertia_yy_kgm2 = 0;   // J_delta_yy for the listed mounts [kg m^2]
  std::array<ServoParams, 3> servo;          // x (trim), y (pitch), z (yaw)
  Vec3 command_limits_rad;                   // gimbal command limits [rad]
  double motor_time_constant_s = 0.02;       // servo motor lag [s]
  double motor_rate_limit_rad_s = deg2rad(200);  // servo motor rate limit [rad/s]
  Vec3 motor_travel_limits_rad;              // motor travel per axis (>= command limits) [rad]
  Vec3 backlash_half_width_rad;              // play per axis [rad]
  ServoParams mount_compliance;              // thrust-axis flex

  Vec3 cda_body_m2 = Vec3::Zero();           // drag area per body axis [m^2]
  Vec3 center_of_pressure_body_m = Vec3::Zero();  // [m]
  bool air_density_isa = true;               // "isa" (only model)

  double command_filter_cutoff_hz = 100;     // first-order command filter [Hz]
  LandingGear landing_gear;
  SensorParams sensors;
  Site site;
  Effects effects;
};

// Loads and validates a vehicle file. Errors are InputError naming the key path.
VehicleParams load_vehicle_file(const std::string& path);
// Same from JSON text; `file_label` names the source in error messages.
VehicleParams parse_vehicle_json(const std::string& json_text, const std::string& file_label = "<vehicle>");

// The engine mounts in force: the listed ones when their number equals
// engine_count, else the ring layout's rule.
std::vector<EngineMount> engine_mounts(const VehicleParams& v);
// J_delta_yy in force: the listed value for the listed mounts, else count * m * r^2.
double gimbal_frame_inertia(const VehicleParams& v);

}  // namespace vtvl
