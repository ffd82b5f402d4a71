// The vehicle model of paper section 2 (eqs. 1-17) on a flat Earth: rigid
// body with the gyroscopic term, gimbal kinematics (eq. 2) and servo (eq. 10),
// throttle dynamics (eqs. 4-5), thrust (eq. 6), actuation summed over the
// engines (eqs. 7-8), body drag from air-relative velocity. The same
// equations serve the NMPC prediction model (drag off, constant mass) and,
// through forward-mode AD, its Jacobians.
#pragma once
#include <vector>

#include "vtvl/mass_properties.hpp"
#include "vtvl/types.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl {

struct EngineGeometry {
  Vec3 position_body_m;  // mount position P_f^i [m]
  Mat3 install;          // R_f^i = R_z(yaw) R_y(pitch) R_x(roll)
};

// Constants of the equations, derived once from a vehicle file.
struct ModelConstants {
  std::vector<EngineGeometry> engines;  // n_j engines
  double thrust_max_each_N = 0;         // T_max per engine [N]
  double kc = 20;                       // eq. 4 [-]
  double ke = 5;                        // eq. 5 [-]
  Vec3 servo_omega_n_rad_s;             // servo natural frequency per axis [rad/s]
  Vec3 servo_zeta;                      // servo damping per axis [-]
  double fuel_idle_kg_s = 0;            // per engine [kg/s]
  double fuel_per_thrust_kg_per_N_s = 0;  // per engine [kg/(N s)]
  Vec3 cda_body_m2 = Vec3::Zero();      // drag area per body axis [m^2]
  Vec3 center_of_pressure_body_m = Vec3::Zero();  // [m]
  double gravity_m_s2 = kStandardGravity;  // flat-Earth gravity along NED down [m/s^2]
  bool drag = true;                     // false: no aerodynamic force (prediction model)
};

// What the air does to the vehicle at this instant.
struct Environment {
  Vec3 wind_ned_m_s = Vec3::Zero();   // wind velocity, NED [m/s]
  double air_density_kg_m3 = 1.225;   // [kg/m^3]
  // Estimated constant disturbances the prediction model carries
  // (offset-free MPC: CG offset, drag and wind the model lacks); zero by default.
  Vec3 force_disturbance_ned_N = Vec3::Zero();     // [N]
  Vec3 moment_disturbance_body_Nm = Vec3::Zero();  // about the CG [N m]
};

struct HoverTrim {
  double throttle_ratio = 0;   // sigma_u = sigma giving thrust = weight [-]
  double throttle_state = 0;   // xi with sigma(xi) = sigma_u [-]
  double thrust_total_N = 0;   // = weight [N]
  bool feasible = false;       // sigma_u <= 1
};

// Forces and moments about the CG in body axes (eq. 8 plus drag).
struct Wrench {
  Vec3 force_body_N = Vec3::Zero();
  Vec3 moment_body_Nm = Vec3::Zero();
};

class VehicleModel {
 public:
  explicit VehicleModel(const VehicleParams& vehicle, double gravity_m_s2 = kStandardGravity, bool drag = true);
  VehicleModel(const VehicleParams& vehicle, const ModelConstants& constants);

  const VehicleParams& vehicle() const { return vehicle_; }
  const ModelConstants& constants() const { return c_; }
  ModelConstants& constants() { return c_; }
  // Allocation-free (mounts resolved once at construction).
  MassProperties mass_properties(double fuel_kg) const { return vtvl::mass_properties(vehicle_, mounts_, fuel_kg); }
  // Fuel on board for a total mass (inverse of mass_properties(...).mass_kg).
  double fuel_for_mass(double mass_kg) const { return mass_kg - dry_mass_kg_; }

  // dx = f(x, u) at the given mass properties and environment (eq. 17).
  void derivative(const State& x, const Input& u, const MassProperties& mp, const Environment& env, State& dx) const;
  // dx and its Jacobians A = df/dx, B = df/du by forward-mode AD.
  void jacobians(const State& x, const Input& u, const MassProperties& mp, const Environment& env, State& dx,
                 StateMatrix& A, InputMatrix& B) const;
  Wrench wrench(const State& x, const MassProperties& mp, const Environment& env) const;

  double effective_throttle(double xi) const;         // sigma(xi), eq. 5
  double throttle_state_for(double sigma) const;      // inverse of eq. 5
  double thrust_each_N(const State& x) const;         // eq. 6
  double fuel_flow_kg_s(const State& x) const;        // total burn rate, >= 0
  HoverTrim hover_trim(double mass_kg) const;
  // The hover equilibrium: body +x up, at rest at `pos`, throttle at trim.
  State hover_state(double mass_kg, const Vec3& pos = Vec3::Zero()) const;
  static Output output(const State& x);               // y = [omega, p, v]

 private:
  VehicleParams vehicle_;
  ModelConstants c_;
  std::vector<EngineMount> mounts_;
  double dry_mass_kg_ = 0;
};

ModelConstants make_model_constants(const VehicleParams& vehicle, double gravity_m_s2 = kStandardGravity,
                                    bool drag = true);

}  // namespace vtvl
