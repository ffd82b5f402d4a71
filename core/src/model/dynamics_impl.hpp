// The right-hand side of eq. 17, templated on the scalar (double or AutoDiff).
#pragma once
#include <cmath>

#include "vtvl/model.hpp"
#include "vtvl/quaternion.hpp"
#include "vtvl/throttle_map.hpp"

namespace vtvl::detail {

using std::abs;
using std::cos;
using std::exp;
using std::sin;

template <class S>
using StateT = Eigen::Matrix<S, kNx, 1>;
template <class S>
using InputT = Eigen::Matrix<S, kNu, 1>;

// Thrust direction of an engine in body axes: R_eff e_x with
// R_eff = R_z(dz) R_y(dy) R_inst R_y(dx) (eq. 2, paper-notes reading).
template <class S>
V3<S> thrust_direction(const Mat3& install, const S& dx, const S& dy, const S& dz) {
  // R_y(dx) e_x = (cos dx, 0, -sin dx)
  const S cx = cos(dx), sx = sin(dx);
  V3<S> d;
  for (int i = 0; i < 3; ++i) d(i) = S(install(i, 0)) * cx - S(install(i, 2)) * sx;
  // R_y(dy)
  const S cy = cos(dy), sy = sin(dy);
  const S ax = cy * d(0) + sy * d(2);
  const S az = -sy * d(0) + cy * d(2);
  d(0) = ax;
  d(2) = az;
  // R_z(dz)
  const S cz = cos(dz), sz = sin(dz);
  const S bx = cz * d(0) - sz * d(1);
  const S by = sz * d(0) + cz * d(1);
  d(0) = bx;
  d(1) = by;
  return d;
}

// Forces and moments about the CG in body axes (eqs. 7-8, drag).
template <class S>
void wrench(const ModelConstants& c, const MassProperties& mp, const StateT<S>& x, const M3<S>& R,
            const Environment& env, V3<S>& F, V3<S>& M) {
  const S sigma = vtvl::effective_throttle<S>(c.ke, x(ix::throttle));
  const S thrust = sigma * S(c.thrust_max_each_N);  // eq. 6, per engine
  F.setZero();
  M.setZero();
  for (const EngineGeometry& e : c.engines) {
    const V3<S> dir = thrust_direction<S>(e.install, x(ix::gimbal), x(ix::gimbal + 1), x(ix::gimbal + 2));
    const V3<S> f = dir * thrust;                                   // eq. 7
    const V3<S> r = (e.position_body_m - mp.cg_body_m).template cast<S>();  // lever arm
    F += f;
    M += r.cross(f);                                                // eq. 8
  }
  if (c.drag) {
    // Body drag per axis from the air-relative velocity, acting at the
    // centre of pressure: F_i = -1/2 rho CdA_i |v_a| v_a,i (|v_a| the norm;
    // 1e-9 m/s under the root keeps derivatives finite at rest).
    const V3<S> v_air_ned = x.template segment<3>(ix::vel) - env.wind_ned_m_s.template cast<S>();
    const V3<S> v_air_body = R.transpose() * v_air_ned;
    using std::sqrt;
    const S speed = sqrt(v_air_body.squaredNorm() + S(1e-18));
    V3<S> fd;
    for (int i = 0; i < 3; ++i) fd(i) = S(-0.5 * env.air_density_kg_m3 * c.cda_body_m2(i)) * speed * v_air_body(i);
    const V3<S> rcp = (c.center_of_pressure_body_m - mp.cg_body_m).template cast<S>();
    F += fd;
    M += rcp.cross(fd);
  }
}

template <class S>
void rhs(const ModelConstants& c, const MassProperties& mp, const Mat3& J_inv, const StateT<S>& x,
         const InputT<S>& u, const Environment& env, StateT<S>& dx) {
  const Quat4<S> q = x.template segment<4>(ix::q);
  const V3<S> w = x.template segment<3>(ix::omega);
  const M3<S> R = quat_to_rotation<S>(q);
  V3<S> F, M;
  wrench<S>(c, mp, x, R, env, F, M);
  M += env.moment_disturbance_body_Nm.template cast<S>();

  dx.template segment<4>(ix::q) = quat_derivative<S>(q, w);                      // eq. 15
  const M3<S> J = mp.inertia_kgm2.template cast<S>();
  dx.template segment<3>(ix::omega) = J_inv.template cast<S>() * (M - w.cross(J * w));  // eq. 16 + gyroscopic
  dx.template segment<3>(ix::pos) = x.template segment<3>(ix::vel);              // eq. 13
  V3<S> g = V3<S>::Zero();
  g(2) = S(c.gravity_m_s2);
  dx.template segment<3>(ix::vel) =
      g + (R * F + env.force_disturbance_ned_N.template cast<S>()) / S(mp.mass_kg);  // eq. 14
  for (int i = 0; i < 3; ++i) {                                                  // eq. 10
    const S wn = S(c.servo_omega_n_rad_s(i)), z = S(c.servo_zeta(i));
    dx(ix::gimbal + i) = x(ix::gimbal_rate + i);
    dx(ix::gimbal_rate + i) = wn * wn * (u(iu::gimbal + i) - x(ix::gimbal + i)) - S(2) * z * wn * x(ix::gimbal_rate + i);
  }
  const S sigma = vtvl::effective_throttle<S>(c.ke, x(ix::throttle));                     // eq. 4
  dx(ix::throttle) = x(ix::throttle_rate);
  dx(ix::throttle_rate) = S(c.kc) * (u(iu::throttle) - sigma) - S(c.kc) * x(ix::throttle_rate);
}

}  // namespace vtvl::detail
