// The parts of the high-fidelity plant's right-hand side (vtvl/plant.hpp for
// the model), each a function of its own inputs so that it can be tested and
// evaluated alone: the actuator chains (command filter, servo motor, backlash,
// eq. 10, mount compliance), the throttle (eqs. 4-5, spool-down), propulsion
// (eq. 6 with scale and ground effect, eqs. 7-8 along the thrust axes), body
// drag, ground contact of the feet, and the translational motion in the
// rotating ECEF frame. plant.cpp composes them; the vectorised bindings
// evaluate them over whole logs.
#pragma once
#include <array>
#include <vector>

#include "vtvl/model.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl::plant_parts {

// The commands the command filter sees: motor commands clamped at the
// motors' travel where the configuration has the motor (mismatch; the ideal
// plant, the comparison model, filters the logged command as it is); a
// running engine's throttle within [idle, 1], a cut one's 0.
Input actuator_input(const VehicleParams& veh, const PlantConfig& cfg, const Input& u_held, double throttle_command,
                     bool engine_on);

// d/dt of the gimbal actuator blocks (px::cmd..px::flex_rate, and the
// throttle's filtered command px::cmd + 3) under the input `u_in` (of
// actuator_input); returns the gimbal accelerations of eq. 10 [rad/s^2].
// Only those entries of dx are written.
Vec3 actuator_derivatives(const PlantConfig& cfg, const Input& u_in, const VecX& x, VecX& dx);

// d/dt of the throttle state and its rate (eqs. 4-5 with the plant's kc, ke;
// first-order spool-down to zero with `spool_down_tau_s` once the engine is
// cut); returns sigma(xi) of eq. 5.
double throttle_derivatives(const PlantConfig& cfg, double spool_down_tau_s, bool engine_on, const VecX& x, VecX& dx);

// The thrust axes' angles [rad]: after the mount compliance when it is on, else the gimbal's.
Vec3 thrust_axis_angles(const PlantConfig& cfg, const VecX& x);

struct Propulsion {
  Vec3 force_body = Vec3::Zero();   // sum of the engines' thrust vectors, body [N]
  Vec3 moment_body = Vec3::Zero();  // their moment about the CG, body [N m]
  double thrust_each = 0;           // [N]
  double fuel_flow = 0;             // all engines [kg/s]
};
// Thrust per engine sigma T_max (eq. 6) times the thrust scale and the ground
// effect at `height_m`, 0 without fuel; directed along each engine's installed
// axis turned by the thrust-axis angles and the misalignment (eqs. 2, 7, 8);
// fuel flow of the running engines.
Propulsion propulsion(const PlantConfig& cfg, const VehicleParams& veh, const std::vector<EngineGeometry>& engines,
                      const Mat3& R_misalignment, double sigma, double fuel_kg, bool engine_on, double height_m,
                      const Vec3& axis_angle, const Vec3& cg_body_m);

struct BodyDrag {
  Vec3 force_body = Vec3::Zero();   // [N]
  Vec3 moment_body = Vec3::Zero();  // about the CG [N m]
};
// F_i = -1/2 rho CdA_i |v_a| v_a,i at the centre of pressure (arm `cp_minus_cg_body_m`).
BodyDrag body_drag(double air_density_kg_m3, const Vec3& cda_body_m2, const Vec3& v_air_body_m_s,
                   const Vec3& cp_minus_cg_body_m);

// The landing gear as the contact model sees it.
struct Feet {
  std::vector<Vec3> body_m;  // foot points, body axes [m]
  double k = 0, c = 0;       // per foot [N/m], [N s/m]
  double mu = 0.6;           // Coulomb friction coefficient [-]
  double slip = 0.01;        // regularisation speed [m/s]
};
Feet feet_of(const LandingGear& gear);

// The altimeter's slant range along its boresight (body -x) from its mount
// (sp.altimeter_position_body_m, body, CG at cg_body_m) to the flat ground at
// ground_down_m (NED down); flag 1 within [range_min, range_max], -1 too close,
// 0 too far or no ground under the beam (range_m then range_max).
struct AltimeterRange {
  double range_m = 0;  // [m]
  int flag = 0;
};
AltimeterRange altimeter_range(const SensorParams& sp, const Mat3& R, const Vec3& p_ned, const Vec3& cg_body_m,
                               double ground_down_m);

// Height of the lowest foot above the ground at `ground_down_m` (NED down) [m].
double feet_height(const Feet& feet, const Vec3& p_ned, const Mat3& R, const Vec3& cg_body_m, double ground_down_m);

struct Contact {
  std::array<double, kMaxFeet> foot_normal_N{};  // per foot [N]
  Vec3 force_ned = Vec3::Zero();                 // ground reaction, NED [N]
  Vec3 moment_body = Vec3::Zero();               // about the CG, body [N m]
  bool contact = false;                          // any foot loaded
};
// Spring-damper feet (normal force k pen + c v_down, never pulling) with
// regularised Coulomb friction -mu fn v_t / sqrt(|v_t|^2 + slip^2).
Contact ground_contact(const Feet& feet, const Vec3& p_ned, const Vec3& v_ned, const Mat3& R, const Vec3& w_rel,
                       const Vec3& cg_body_m, double ground_down_m);

// Where the plant sits on the Earth and which terms of the motion are on.
struct EcefFrame {
  Vec3 site_ecef_m = Vec3::Zero();        // the site's ECEF point [m]
  Mat3 R_ned_to_ecef = Mat3::Identity();  // site NED -> ECEF
  Vec3 earth_rate_ecef = Vec3::Zero();    // Omega (zero when the Earth does not turn) [rad/s]
  double flat_gravity_m_s2 = 9.8;         // the flat-Earth gravity [m/s^2]
};
// Acceleration relative to the Earth in ECEF axes at the offset `dr` from
// the site with the velocity `v_ecef`: J2 (or point-mass) gravitation plus
// the centrifugal term, the Coriolis term -2 Omega x v, and the applied force
// `force_ned` over the mass. Flat Earth: constant gravity along site down.
Vec3 ecef_acceleration(const PlantConfig& cfg, const EcefFrame& frame, const Vec3& dr, const Vec3& v_ecef,
                       const Vec3& force_ned, double mass_kg);

}  // namespace vtvl::plant_parts

namespace vtvl::plant_parts {

// The actuator chains alone (command filter, servo motor, backlash, eq. 10,
// mount compliance, throttle with its transport delay and spool-down) under
// zero-order-held commands: `u_cmd` row k (motor commands x, y, z [rad],
// throttle ratio) in force from t_cmd[k] (strictly increasing, t_cmd[0] <= 0
// holds from the start), the engines on while engine_on[k] (empty: always).
// They start at rest at the gimbal angles `gimbal0` and the steady throttle
// ratio `sigma0`, as Plant::reset starts them; the body's motion does not act
// on them. Integrated by Dormand-Prince with the plant's tolerances and
// largest step (the IMU period), restarted at every command, delayed
// throttle switch, IMU instant (where the plant stops) and output instant.
// Returns per instant of `t_out`
// (non-decreasing, >= 0) the plant state vector with only the actuator
// blocks (px::cmd .. px::throttle_rate) filled.
std::vector<VecX> actuator_chain(const VehicleParams& veh, const PlantConfig& cfg, const std::vector<double>& t_cmd,
                                 const std::vector<Input>& u_cmd, const std::vector<bool>& engine_on,
                                 const Vec3& gimbal0, double sigma0, const std::vector<double>& t_out);

}  // namespace vtvl::plant_parts
