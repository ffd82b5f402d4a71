// The EKF of paper section 3: an error-state (multiplicative) extended Kalman
// filter run at the controller rate (10 Hz) on all sensor samples since its
// last update, giving the NMPC its 21-state (eq. 1) in the controller's
// convention plus the gyro bias and the full covariance.
//
// Design: the IMU drives a strapdown mechanisation; it is not a measurement.
//   Gyro and accelerometer at 200 Hz are far more accurate over 5 ms than any
//   force/moment model of this vehicle could be (unknown wind and drag, ground
//   contact, CG offset, servo reaction torques), so attitude, velocity and
//   position are propagated by integrating them (trapezoidal rule between
//   samples) in the site's local NED frame, which is fixed in ECEF:
//     q_dot = 1/2 q o (omega_gyro - b - R(q)' Omega_n)      (eq. 15 with NED rate)
//     v_dot = R(q) f_accel + g_n(p) - 2 Omega_n x v         (J2 gravity + centrifugal, Coriolis)
//     p_dot = v
//   with Omega_n the Earth rate in NED at the site's latitude
//   (wgs84::kEarthRate_rad_s) and g_n the plumb-line gravity of the plant's
//   Earth model at the current position. Gyro and accelerometer noise enter
//   as process noise (density^2 * rate * dt^2 per sample); the gyro bias is a
//   first-order Gauss-Markov process (bias_instability, correlation time).
//   Body rates relative to NED (what the NMPC expects) are the last gyro
//   sample minus the bias estimate minus R(q)' Omega_n.
//   Corrections: attitude (50 Hz, error q_meas = q_true o exp(n)), NED
//   position and velocity (10 Hz).
//
// Actuators (unmeasured states): the EKF runs the same actuator chain as the
// plant, driven by the commands it was given - command filter (first order),
//   servo motor (first-order lag, rate limit), backlash play, eq. 10
//   spring-damper to the gimbal, mount compliance flex to the thrust axis -
//   and the throttle dynamics of eqs. 4-5. The deterministic stages (command
//   filter, motor) are propagated exactly; the play, the gimbal, its rate, the
//   flex and its rate per axis, and xi with its rate, carry covariance. The
//   play operator (per substep p+ = clamp(p, m - hw, m + hw), the plant's
//   projection) is smoothed where its Jacobian is needed: the Jacobian is that
//   of p + softplus_eps(m - hw - p) - softplus_eps(p - m - hw), i.e.
//   dp+/dp = 1 - logistic((m - hw - p)/eps) - logistic((p - m - hw)/eps).
//   (The mean keeps the exact clamp: the soft clamp's mean creeps by about
//   eps ln 2 per substep while the motor rests on a flank.) The linear servo and
//   flex stages are discretised exactly (matrix exponential, input held at the
//   substep's mean play). Backlash (+ motor) and mount compliance are switched
//   by controller.ekf.process_model_includes ("gimbal_backlash",
//   "mount_compliance"), with the vehicle file's values (effects override the
//   base values as in the plant); the NMPC's prediction model has neither
//   (except in II-naive, whose prediction carries the play: nmpc.hpp).
//   Gimbal encoders (200 Hz, gimbal side of the backlash, before the flex)
//   correct the gimbal states when present and enabled; the load cell (a
//   thrust-bench sensor) corrects xi when enabled (off by default).
//   Without measurements the actuator estimate is the model's replica.
//   The output gimbal angles are what points the thrust: the flex angles
//   when mount compliance is modelled, else the gimbal angles.
//
// Covariance: the error state below. No measurement couples the navigation
// block with the actuator blocks, nor one gimbal axis with another, so the
// covariance stays block diagonal (navigation 12, three axes of 5, throttle
// 2); it is stored and propagated by blocks (cheap) and returned in full.
// Updates are in Joseph form and symmetrised; a measurement whose NIS exceeds
// the chi-square gate is rejected and counted (after max_consecutive_rejections
// rejections in a row of one kind the next one is accepted, so a filter that
// has lost lock recovers). Non-finite samples are skipped and counted; a
// non-finite result restores the state before the update.
//
// Mass: the controller's own bookkeeping, the fuel flow per engine
// idle + per_thrust * T integrated over the commanded throttle, T = sigma_u
// T_max (the DESIGN convention; it does not depend on the estimate).
//
// Lifecycle: setup() allocates; reset() and update() allocate nothing.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "vtvl/controller.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/types.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl {

// Layout of the error state (the covariance's rows and columns).
namespace ie {
constexpr int att = 0;          // attitude error, q_true = q_hat o exp(d theta), body axes [rad] (3)
constexpr int pos = 3;          // NED position error [m] (3)
constexpr int vel = 6;          // NED velocity error [m/s] (3)
constexpr int gyro_bias = 9;    // gyro bias error [rad/s] (3)
constexpr int nav = 12;         // size of the navigation block
constexpr int axis = 12;        // gimbal axis i (x trim, y pitch, z yaw) starts at axis + axis_size * i
constexpr int axis_size = 5;    // per axis: play, gimbal, gimbal rate, flex, flex rate
constexpr int play = 0;         // gimbal side of the backlash [rad] (offset in an axis block)
constexpr int gimbal = 1;       // gimbal angle (what the encoder measures) [rad]
constexpr int gimbal_rate = 2;  // its rate [rad/s]
constexpr int flex = 3;         // thrust-axis angle after the mount flex [rad] (inactive without compliance)
constexpr int flex_rate = 4;    // its rate [rad/s] (inactive without compliance)
constexpr int throttle = 27;    // throttle state xi [-]
constexpr int throttle_rate = 28;  // its rate [1/s]
constexpr int n = 29;           // error-state dimension
}  // namespace ie

using EkfCovariance = Eigen::Matrix<double, ie::n, ie::n>;

// Settings of the EKF. Defaults: the paper's controller file, encoders on.
// Call validate() (setup does).
struct EkfSettings {
  double rate_hz = 10;                              // nominal update rate (the controller's) [Hz]
  bool model_backlash = true;                       // play operator in the process model ("gimbal_backlash")
  bool model_motor = true;                          // servo motor lag and rate limit (the hardware of the play)
  bool model_compliance = true;                     // mount flex in the process model ("mount_compliance")
  double backlash_smoothing_rad = deg2rad(0.02);    // softplus width eps of the smooth play [rad]
  int actuator_substeps = 5;                        // actuator substeps per IMU interval [-]
  bool use_encoders = true;                         // correct the gimbal states with encoder samples
  bool use_load_cell = false;                       // correct xi with load-cell samples (thrust bench)
  bool earth_rotation = true;                       // Earth rate in the gyro model and Coriolis in v_dot
  double gravity_override_m_s2 = 0;                 // > 0: constant gravity along NED down; 0: J2 + centrifugal [m/s^2]
  double gyro_bias_correlation_time_s = 100;        // Gauss-Markov time of the bias wander [s]
  double play_noise_rad_sqrt_s = deg2rad(0.05);     // random walk of the play (model error) [rad/sqrt(s)]
  double gimbal_accel_noise_rad_s_sqrt_s = 0.2;     // white gimbal acceleration (model error) [rad/s/sqrt(s)]
  double flex_accel_noise_rad_s_sqrt_s = 0.2;       // white flex acceleration (model error) [rad/s/sqrt(s)]
  double throttle_accel_noise_sqrt_s = 0.05;        // white xi acceleration (model error) [1/s/sqrt(s)]
  double initial_attitude_sigma_rad = deg2rad(1);   // initial attitude error, per axis [rad]
  double initial_position_sigma_m = 0.05;           // initial position error, per axis [m]
  double initial_velocity_sigma_m_s = 0.05;         // initial velocity error, per axis [m/s]
  double initial_gyro_bias_sigma_rad_s = 2e-3;      // initial gyro bias error, per axis [rad/s]
  double initial_gimbal_sigma_rad = deg2rad(0.05);  // initial play, gimbal and flex error [rad]
  double initial_gimbal_rate_sigma_rad_s = 0.01;    // initial gimbal and flex rate error [rad/s]
  double initial_throttle_sigma = 0.01;             // initial xi error [-]
  double initial_throttle_rate_sigma = 0.01;        // initial xi rate error [1/s]
  double nis_gate_z = 5.0;                          // gate: chi-square quantile at this normal quantile [-]
  int max_consecutive_rejections = 10;              // rejections of one kind in a row before one is forced in

  void validate() const;                            // throws vtvl::InputError naming the bad field
};

// The EKF section of a controller file as settings (process_model_includes
// switch backlash + motor and compliance; the rest default).
EkfSettings ekf_settings(const EkfConfig& config);

enum class EkfStatus {
  ok,             // update done
  not_setup,      // update() before setup()/reset(): nothing done
  non_finite,     // the update produced a non-finite value: the state before it was kept
};
const char* to_string(EkfStatus s);

// Counters since reset() and figures of the last update.
struct EkfInfo {
  EkfStatus status = EkfStatus::not_setup;  // outcome of the last update
  long imu_samples = 0;                     // IMU samples used
  long attitude_accepted = 0;               // attitude updates applied
  long attitude_rejected = 0;               // attitude samples gated out
  long position_accepted = 0;               // position + velocity updates applied
  long position_rejected = 0;               // position + velocity samples gated out
  long encoder_accepted = 0;                // encoder axis updates applied
  long encoder_rejected = 0;                // encoder axis samples gated out
  long load_cell_accepted = 0;              // load-cell updates applied
  long load_cell_rejected = 0;              // load-cell samples gated out
  long forced_accepts = 0;                  // samples accepted past the gate after a rejection streak
  long non_finite_samples = 0;              // samples skipped for a non-finite value
  long late_samples = 0;                    // samples older than the filter time (applied at the filter time)
  long covariance_repairs = 0;              // covariance blocks made positive definite again
  double nis = 0;                           // sum of the NIS of the updates applied in the last update() [-]
  int nis_dof = 0;                          // their summed dimension (E[nis] = nis_dof when consistent)
  double nis_position = 0;                  // NIS of the last position + velocity update (6 dof) [-]
  double nis_attitude = 0;                  // NIS of the last attitude update (3 dof) [-]
};

// A command and the instant from which it is held (zero-order hold).
struct EkfCommand {
  double t_s = 0;   // start of the hold [s]
  Input u;          // command [rad, rad, rad, -]
};

class Ekf {
 public:
  Ekf();
  ~Ekf();
  Ekf(const Ekf&) = delete;
  Ekf& operator=(const Ekf&) = delete;

  // Builds the models from the vehicle file (sensors, site, actuators, mass).
  // Throws vtvl::InputError on bad settings.
  void setup(const VehicleParams& vehicle, const EkfSettings& settings);
  // Starts at time t_s from the 21-state x0 (its gimbal block taken as the
  // whole actuator chain at rest; xi and its rate as given), the gyro bias,
  // the fuel on board (< 0: the vehicle's initial fuel) and the initial
  // covariance from the settings' sigmas (or P0).
  void reset(double t_s, const State& x0, const Vec3& gyro_bias_rad_s = Vec3::Zero(), double fuel_kg = -1);
  void reset(double t_s, const State& x0, const Vec3& gyro_bias_rad_s, double fuel_kg, const EkfCovariance& P0);
  // The initial covariance reset() uses: diagonal from the settings' sigmas.
  EkfCovariance initial_covariance() const;

  // One update to t_end_s on the samples in (last update, t_end_s] (in time
  // order, as Plant::step appends them), with u_held applied over the
  // interval. Ends with the estimate at t_end_s.
  EkfStatus update(double t_end_s, const std::vector<SensorSample>& samples, const Input& u_held);
  // Same with commands switching inside the interval (sorted by t_s; the
  // first one in force from the start of the interval at the latest).
  EkfStatus update(double t_end_s, const std::vector<SensorSample>& samples, const std::vector<EkfCommand>& commands);

  double time_s() const;
  // The 21-state of eq. 1: q body->NED, body rates relative to NED, NED
  // position and velocity, the gimbal angles and rates that point the thrust
  // (after the flex when compliance is modelled), xi and its rate.
  const State& state() const;
  Vec3 gyro_bias_rad_s() const;
  // The gimbal side of the backlash, the gimbal (encoder) angles and the
  // motor angles (diagnostics; state() holds what points the thrust).
  Vec3 play_rad() const;
  Vec3 gimbal_rad() const;
  Vec3 motor_rad() const;
  // Full error-state covariance (layout ie::).
  EkfCovariance covariance() const;
  // Covariance of the body-rate estimate: bias + one gyro sample's noise [rad^2/s^2].
  Mat3 omega_covariance() const;
  double mass_kg() const;  // controller's mass: dry + fuel from the commanded throttle [kg]
  double fuel_kg() const;  // [kg]
  const EkfInfo& info() const;
  const EkfSettings& settings() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace vtvl
