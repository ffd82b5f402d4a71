// VehicleModel: eq. 17 on doubles, and its Jacobians by forward-mode AD
// (Eigen's fixed-size AutoDiffScalar over the 21 states and 4 inputs).
#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>

#include "model/dynamics_impl.hpp"
#include "vtvl/model.hpp"

namespace vtvl {

using AdDerivative = Eigen::Matrix<double, kNx + kNu, 1>;
using Ad = Eigen::AutoDiffScalar<AdDerivative>;

ModelConstants make_model_constants(const VehicleParams& v, double gravity_m_s2, bool drag) {
  ModelConstants c;
  for (const EngineMount& m : engine_mounts(v))
    c.engines.push_back(EngineGeometry{m.position_body_m, euler_zyx_to_rotation(m.install_euler_rad)});
  c.thrust_max_each_N = v.thrust_max_each_N;
  c.kc = v.throttle_kc;
  c.ke = v.throttle_ke;
  for (int i = 0; i < 3; ++i) {
    c.servo_omega_n_rad_s(i) = 2 * kPi * v.servo[i].natural_freq_hz;
    c.servo_zeta(i) = v.servo[i].damping_ratio;
  }
  c.fuel_idle_kg_s = v.fuel_idle_kg_s;
  c.fuel_per_thrust_kg_per_N_s = v.fuel_per_thrust_kg_per_N_s;
  c.cda_body_m2 = v.cda_body_m2;
  c.center_of_pressure_body_m = v.center_of_pressure_body_m;
  c.gravity_m_s2 = gravity_m_s2;
  c.drag = drag;
  return c;
}

VehicleModel::VehicleModel(const VehicleParams& vehicle, double gravity_m_s2, bool drag)
    : VehicleModel(vehicle, make_model_constants(vehicle, gravity_m_s2, drag)) {}

VehicleModel::VehicleModel(const VehicleParams& vehicle, const ModelConstants& constants)
    : vehicle_(vehicle), c_(constants), mounts_(engine_mounts(vehicle)),
      dry_mass_kg_(dry_mass_properties(vehicle).mass_kg) {}

void VehicleModel::derivative(const State& x, const Input& u, const MassProperties& mp, const Environment& env,
                              State& dx) const {
  const Mat3 J_inv = mp.inertia_kgm2.inverse();
  detail::rhs<double>(c_, mp, J_inv, x, u, env, dx);
}

void VehicleModel::jacobians(const State& x, const Input& u, const MassProperties& mp, const Environment& env,
                             State& dx, StateMatrix& A, InputMatrix& B) const {
  Eigen::Matrix<Ad, kNx, 1> xa, dxa;
  Eigen::Matrix<Ad, kNu, 1> ua;
  for (int i = 0; i < kNx; ++i) xa(i) = Ad(x(i), kNx + kNu, i);
  for (int j = 0; j < kNu; ++j) ua(j) = Ad(u(j), kNx + kNu, kNx + j);
  const Mat3 J_inv = mp.inertia_kgm2.inverse();
  detail::rhs<Ad>(c_, mp, J_inv, xa, ua, env, dxa);
  for (int i = 0; i < kNx; ++i) {
    dx(i) = dxa(i).value();
    const AdDerivative& d = dxa(i).derivatives();
    // A derivative-free expression (e.g. a constant) carries a zero-size vector.
    if (d.size() == 0) {
      A.row(i).setZero();
      B.row(i).setZero();
      continue;
    }
    A.row(i) = d.head<kNx>().transpose();
    B.row(i) = d.tail<kNu>().transpose();
  }
}

Wrench VehicleModel::wrench(const State& x, const MassProperties& mp, const Environment& env) const {
  Wrench w;
  const Mat3 R = quat_to_rotation<double>(x.segment<4>(ix::q));
  detail::wrench<double>(c_, mp, x, R, env, w.force_body_N, w.moment_body_Nm);
  return w;
}

double VehicleModel::effective_throttle(double xi) const { return vtvl::effective_throttle<double>(c_.ke, xi); }

double VehicleModel::throttle_state_for(double sigma) const { return vtvl::throttle_state_for(c_.ke, sigma); }

double VehicleModel::thrust_each_N(const State& x) const {
  return effective_throttle(x(ix::throttle)) * c_.thrust_max_each_N;
}

double VehicleModel::fuel_flow_kg_s(const State& x) const {
  const double t = std::max(0.0, thrust_each_N(x));
  return static_cast<double>(c_.engines.size()) * (c_.fuel_idle_kg_s + c_.fuel_per_thrust_kg_per_N_s * t);
}

HoverTrim VehicleModel::hover_trim(double mass_kg) const {
  HoverTrim h;
  h.thrust_total_N = mass_kg * c_.gravity_m_s2;
  h.throttle_ratio = h.thrust_total_N / (c_.thrust_max_each_N * static_cast<double>(c_.engines.size()));
  h.feasible = h.throttle_ratio <= 1.0;
  h.throttle_state = throttle_state_for(h.throttle_ratio);  // full throttle when too heavy to hover
  return h;
}

State VehicleModel::hover_state(double mass_kg, const Vec3& pos) const {
  State x = State::Zero();
  x.segment<4>(ix::q) << std::cos(kPi / 4), 0, std::sin(kPi / 4), 0;  // pitch +90 deg: body +x up
  x.segment<3>(ix::pos) = pos;
  x(ix::throttle) = hover_trim(mass_kg).throttle_state;
  return x;
}

Output VehicleModel::output(const State& x) {
  Output y;
  y << x.segment<3>(ix::omega), x.segment<3>(ix::pos), x.segment<3>(ix::vel);
  return y;
}

}  // namespace vtvl
