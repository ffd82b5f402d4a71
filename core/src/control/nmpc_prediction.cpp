// RK4 of the prediction model and its sensitivities: with S = d x_s / d(x, u)
// the stage derivatives are dk_i = A_i (S + c_i h dk_{i-1}) + [0 B_i], and
// S_next = S + h/6 (dk_1 + 2 dk_2 + 2 dk_3 + dk_4), the exact Jacobian of the
// discrete RK4 map. A_i, B_i are the hand-written block Jacobians of the
// drag-free model (StageJacobian), so each product touches only their ~90
// nonzeros instead of the dense 21 x 21.
#include "control/nmpc_prediction.hpp"

#include <cmath>

#include "vtvl/quaternion.hpp"
#include "vtvl/throttle_map.hpp"

namespace vtvl::nmpc {

namespace {

// Without drag nothing depends on p or v, so the columns of S for p_0, v_0
// are constant (identity, and Ts I of p in v_0): the chain carries the other
// 19 columns [q, omega, gimbal, gimbal rate, throttle, throttle rate, u],
// row-major so the block products run along contiguous rows.
constexpr int kFreeCols = kNx + kNu - 6;
constexpr int kColAct = ix::gimbal - 6;  // first actuator column of the reduced S
constexpr int kColU = kNx - 6;           // first input column of the reduced S
using SensR = Eigen::Matrix<double, kNx, kFreeCols, Eigen::RowMajor>;

// Constants of the linear actuator rows.
struct ActuatorConstants {
  Vec3 wn2;   // omega_n^2 per gimbal axis
  Vec3 c2zw;  // 2 zeta omega_n per gimbal axis
  double kc = 0;
};

ActuatorConstants actuator_constants(const ModelConstants& c) {
  ActuatorConstants a;
  for (int i = 0; i < 3; ++i) {
    a.wn2(i) = c.servo_omega_n_rad_s(i) * c.servo_omega_n_rad_s(i);
    a.c2zw(i) = 2.0 * c.servo_zeta(i) * c.servo_omega_n_rad_s(i);
  }
  a.kc = c.kc;
  return a;
}

// Columns of the reduced S that can be nonzero, by row block: q, p and v rows
// all 19; omega rows not the q columns (15); actuator rows only the actuator
// and input columns (12). The other entries stay zero and are never touched.
constexpr int kColsW = kFreeCols - 4;
constexpr int kColsAct = kFreeCols - kColAct;

// dk = A St + [0 B] with A, B given by their blocks (nonzero columns only).
void chain(const StageJacobian& J, const ActuatorConstants& a, const SensR& St, SensR& dk) {
  dk.middleRows<4>(ix::q).noalias() = J.qq * St.middleRows<4>(ix::q);
  dk.middleRows<4>(ix::q).noalias() += J.qw * St.middleRows<3>(ix::omega);
  auto dw = dk.middleRows<3>(ix::omega).rightCols<kColsW>();
  dw.noalias() = J.ww * St.middleRows<3>(ix::omega).rightCols<kColsW>();
  dw.noalias() += J.wg * St.middleRows<3>(ix::gimbal).rightCols<kColsW>();
  dw.noalias() += J.wt * St.row(ix::throttle).rightCols<kColsW>();
  dk.middleRows<3>(ix::pos) = St.middleRows<3>(ix::vel);
  dk.middleRows<3>(ix::vel).noalias() = J.vq * St.middleRows<4>(ix::q);
  auto dv = dk.middleRows<3>(ix::vel).rightCols<kColsAct>();
  dv.noalias() += J.vg * St.middleRows<3>(ix::gimbal).rightCols<kColsAct>();
  dv.noalias() += J.vt * St.row(ix::throttle).rightCols<kColsAct>();
  dk.middleRows<3>(ix::gimbal).rightCols<kColsAct>() = St.middleRows<3>(ix::gimbal_rate).rightCols<kColsAct>();
  for (int i = 0; i < 3; ++i) {
    dk.row(ix::gimbal_rate + i).rightCols<kColsAct>() =
        -a.wn2(i) * St.row(ix::gimbal + i).rightCols<kColsAct>() -
        a.c2zw(i) * St.row(ix::gimbal_rate + i).rightCols<kColsAct>();
    dk(ix::gimbal_rate + i, kColU + iu::gimbal + i) += a.wn2(i);
  }
  dk.row(ix::throttle).rightCols<kColsAct>() = St.row(ix::throttle_rate).rightCols<kColsAct>();
  dk.row(ix::throttle_rate).rightCols<kColsAct>() = J.tt * St.row(ix::throttle).rightCols<kColsAct>() -
                                                    a.kc * St.row(ix::throttle_rate).rightCols<kColsAct>();
  dk(ix::throttle_rate, kColU + iu::throttle) += a.kc;
}

// out = x + c y on the nonzero columns of each row block (see chain).
void axpy(SensR& out, const SensR& x, double c, const SensR& y) {
  out.middleRows<4>(ix::q) = x.middleRows<4>(ix::q) + c * y.middleRows<4>(ix::q);
  out.middleRows<3>(ix::omega).rightCols<kColsW>() =
      x.middleRows<3>(ix::omega).rightCols<kColsW>() + c * y.middleRows<3>(ix::omega).rightCols<kColsW>();
  out.middleRows<6>(ix::pos) = x.middleRows<6>(ix::pos) + c * y.middleRows<6>(ix::pos);
  out.bottomRows<8>().rightCols<kColsAct>() =
      x.bottomRows<8>().rightCols<kColsAct>() + c * y.bottomRows<8>().rightCols<kColsAct>();
}

// Cross-product matrix: skew(a) b = a x b.
Mat3 skew(const Vec3& a) {
  Mat3 S;
  S << 0, -a(2), a(1), a(2), 0, -a(0), -a(1), a(0), 0;
  return S;
}

}  // namespace

void Prediction::simulate(const State& x, const Input& u, State& x_next) const {
  const double h = sample_time_s / substeps;
  State xs = x, k1, k2, k3, k4, xt;
  for (int s = 0; s < substeps; ++s) {
    model->derivative(xs, u, mp, env, k1);
    xt = xs + 0.5 * h * k1;
    model->derivative(xt, u, mp, env, k2);
    xt = xs + 0.5 * h * k2;
    model->derivative(xt, u, mp, env, k3);
    xt = xs + h * k3;
    model->derivative(xt, u, mp, env, k4);
    xs += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  x_next = xs;
}

void Prediction::stage_jacobian(const State& x, const Input& u, const Mat3& J_inv, State& dx,
                                StageJacobian& J) const {
  const ModelConstants& c = model->constants();
  const Vec4 q = x.segment<4>(ix::q);
  const Vec3 w = x.segment<3>(ix::omega);
  const Mat3 R = quat_to_rotation<double>(q);

  // Throttle: sigma(xi) (eq. 5) and thrust per engine (eq. 6).
  const double xi = x(ix::throttle);
  const double sigma = effective_throttle(c.ke, xi);
  const double dsigma = effective_throttle_slope(c.ke, xi);
  const double T = sigma * c.thrust_max_each_N, dT = dsigma * c.thrust_max_each_N;

  // Sum over the engines of the thrust direction and its moment arm, with
  // their derivatives in the three gimbal angles (eqs. 2, 7, 8).
  const double gx = x(ix::gimbal), gy = x(ix::gimbal + 1), gz = x(ix::gimbal + 2);
  const double cx = std::cos(gx), sx = std::sin(gx), cy = std::cos(gy), sy = std::sin(gy);
  const double cz = std::cos(gz), sz = std::sin(gz);
  Vec3 Fs = Vec3::Zero(), Ms = Vec3::Zero();
  Mat3 dFs = Mat3::Zero(), dMs = Mat3::Zero();
  auto ry = [&](const Vec3& v) { return Vec3(cy * v(0) + sy * v(2), v(1), -sy * v(0) + cy * v(2)); };
  auto dry = [&](const Vec3& v) { return Vec3(-sy * v(0) + cy * v(2), 0.0, -cy * v(0) - sy * v(2)); };
  auto rz = [&](const Vec3& v) { return Vec3(cz * v(0) - sz * v(1), sz * v(0) + cz * v(1), v(2)); };
  auto drz = [&](const Vec3& v) { return Vec3(-sz * v(0) - cz * v(1), cz * v(0) - sz * v(1), 0.0); };
  for (const EngineGeometry& e : c.engines) {
    const Vec3 a = e.install.col(0), b = e.install.col(2);
    const Vec3 d = a * cx - b * sx;  // R_inst R_y(gx) e_x
    const Vec3 dd = -a * sx - b * cx;
    const Vec3 ey = ry(d);
    const Vec3 dir = rz(ey);
    const Vec3 r = e.position_body_m - mp.cg_body_m;
    Fs += dir;
    Ms += r.cross(dir);
    Vec3 dcol[3];
    dcol[0] = rz(ry(dd));
    dcol[1] = rz(dry(d));
    dcol[2] = drz(ey);
    for (int i = 0; i < 3; ++i) {
      dFs.col(i) += dcol[i];
      dMs.col(i) += r.cross(dcol[i]);
    }
  }
  const Vec3 F = T * Fs;
  const Vec3 M = T * Ms + env.moment_disturbance_body_Nm;

  // Attitude kinematics (eq. 15).
  dx(0) = -0.5 * (q(1) * w(0) + q(2) * w(1) + q(3) * w(2));
  dx(1) = 0.5 * (q(0) * w(0) + q(2) * w(2) - q(3) * w(1));
  dx(2) = 0.5 * (q(0) * w(1) + q(3) * w(0) - q(1) * w(2));
  dx(3) = 0.5 * (q(0) * w(2) + q(1) * w(1) - q(2) * w(0));
  J.qq << 0, -w(0), -w(1), -w(2),  //
      w(0), 0, w(2), -w(1),         //
      w(1), -w(2), 0, w(0),         //
      w(2), w(1), -w(0), 0;
  J.qq *= 0.5;
  J.qw << -q(1), -q(2), -q(3),  //
      q(0), -q(3), q(2),         //
      q(3), q(0), -q(1),         //
      -q(2), q(1), q(0);
  J.qw *= 0.5;

  // Rotational dynamics with the gyroscopic term (eq. 16).
  const Mat3& Jb = mp.inertia_kgm2;
  const Vec3 Jw = Jb * w;
  dx.segment<3>(ix::omega) = J_inv * (M - w.cross(Jw));
  J.ww.noalias() = -J_inv * (skew(w) * Jb - skew(Jw));
  J.wg.noalias() = T * (J_inv * dMs);
  J.wt.noalias() = dT * (J_inv * Ms);

  // Translation (eqs. 13-14).
  dx.segment<3>(ix::pos) = x.segment<3>(ix::vel);
  const Vec3 RF = R * F;
  dx.segment<3>(ix::vel) = (RF + env.force_disturbance_ned_N) / mp.mass_kg;
  dx(ix::vel + 2) += c.gravity_m_s2;
  const double qw0 = q(0), qx = q(1), qy = q(2), qz = q(3);
  const double inv_m = 1.0 / mp.mass_kg;
  const double f0 = F(0), f1 = F(1), f2 = F(2);
  J.vq.col(0) << -qz * f1 + qy * f2, qz * f0 - qx * f2, -qy * f0 + qx * f1;
  J.vq.col(1) << qy * f1 + qz * f2, qy * f0 - 2 * qx * f1 - qw0 * f2, qz * f0 + qw0 * f1 - 2 * qx * f2;
  J.vq.col(2) << -2 * qy * f0 + qx * f1 + qw0 * f2, qx * f0 + qz * f2, -qw0 * f0 + qz * f1 - 2 * qy * f2;
  J.vq.col(3) << -2 * qz * f0 - qw0 * f1 + qx * f2, qw0 * f0 - 2 * qz * f1 + qy * f2, qx * f0 + qy * f1;
  J.vq *= 2.0 * inv_m;
  J.vg.noalias() = (T * inv_m) * (R * dFs);
  J.vt.noalias() = (dT * inv_m) * (R * Fs);

  // Gimbal servo (eq. 10) and throttle (eq. 4).
  for (int i = 0; i < 3; ++i) {
    const double wn = c.servo_omega_n_rad_s(i), z = c.servo_zeta(i);
    dx(ix::gimbal + i) = x(ix::gimbal_rate + i);
    dx(ix::gimbal_rate + i) = wn * wn * (u(iu::gimbal + i) - x(ix::gimbal + i)) - 2.0 * z * wn * x(ix::gimbal_rate + i);
  }
  dx(ix::throttle) = x(ix::throttle_rate);
  dx(ix::throttle_rate) = c.kc * (u(iu::throttle) - sigma) - c.kc * x(ix::throttle_rate);
  J.tt = -c.kc * dsigma;
}

void Prediction::analytic_jacobians(const State& x, const Input& u, State& dx, StateMatrix& A,
                                    InputMatrix& B) const {
  StageJacobian J;
  stage_jacobian(x, u, mp.inertia_kgm2.inverse(), dx, J);
  const ActuatorConstants a = actuator_constants(model->constants());
  A.setZero();
  B.setZero();
  A.block<4, 4>(ix::q, ix::q) = J.qq;
  A.block<4, 3>(ix::q, ix::omega) = J.qw;
  A.block<3, 3>(ix::omega, ix::omega) = J.ww;
  A.block<3, 3>(ix::omega, ix::gimbal) = J.wg;
  A.block<3, 1>(ix::omega, ix::throttle) = J.wt;
  A.block<3, 3>(ix::pos, ix::vel).setIdentity();
  A.block<3, 4>(ix::vel, ix::q) = J.vq;
  A.block<3, 3>(ix::vel, ix::gimbal) = J.vg;
  A.block<3, 1>(ix::vel, ix::throttle) = J.vt;
  A.block<3, 3>(ix::gimbal, ix::gimbal_rate).setIdentity();
  for (int i = 0; i < 3; ++i) {
    A(ix::gimbal_rate + i, ix::gimbal + i) = -a.wn2(i);
    A(ix::gimbal_rate + i, ix::gimbal_rate + i) = -a.c2zw(i);
    B(ix::gimbal_rate + i, iu::gimbal + i) = a.wn2(i);
  }
  A(ix::throttle, ix::throttle_rate) = 1.0;
  A(ix::throttle_rate, ix::throttle) = J.tt;
  A(ix::throttle_rate, ix::throttle_rate) = -a.kc;
  B(ix::throttle_rate, iu::throttle) = a.kc;
}

void Prediction::simulate_with_sensitivity(const State& x, const Input& u, State& x_next, Sens& S_out) const {
  if (model->constants().drag) {
    simulate_with_sensitivity_ad(x, u, x_next, S_out);
    return;
  }
  const double h = sample_time_s / substeps;
  const Mat3 J_inv = mp.inertia_kgm2.inverse();
  const ActuatorConstants a = actuator_constants(model->constants());
  State xs = x, k1, k2, k3, k4, xt;
  StageJacobian J;
  SensR S, St, dk, acc;
  S.setZero();
  St.setZero();
  dk.setZero();
  acc.setZero();
  S.topLeftCorner<7, 7>().setIdentity();                   // q, omega
  S.block<8, 8>(ix::gimbal, kColAct).setIdentity();        // actuators
  double pv = 0;  // d p / d v_0 (scalar times I), accumulated as the chain would
  for (int s = 0; s < substeps; ++s) {
    pv = (((pv + h / 6.0) + h / 3.0) + h / 3.0) + h / 6.0;
    stage_jacobian(xs, u, J_inv, k1, J);
    chain(J, a, S, dk);
    axpy(acc, S, h / 6.0, dk);

    xt = xs + 0.5 * h * k1;
    axpy(St, S, 0.5 * h, dk);
    stage_jacobian(xt, u, J_inv, k2, J);
    chain(J, a, St, dk);
    axpy(acc, acc, h / 3.0, dk);

    xt = xs + 0.5 * h * k2;
    axpy(St, S, 0.5 * h, dk);
    stage_jacobian(xt, u, J_inv, k3, J);
    chain(J, a, St, dk);
    axpy(acc, acc, h / 3.0, dk);

    xt = xs + h * k3;
    axpy(St, S, h, dk);
    stage_jacobian(xt, u, J_inv, k4, J);
    chain(J, a, St, dk);
    axpy(S, acc, h / 6.0, dk);

    xs += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  x_next = xs;
  S_out.leftCols<7>() = S.leftCols<7>();
  S_out.middleCols<6>(ix::pos).setZero();
  S_out.block<6, 6>(ix::pos, ix::pos).setIdentity();
  S_out.block<3, 3>(ix::pos, ix::vel).diagonal().setConstant(pv);
  S_out.rightCols<kNx + kNu - ix::gimbal>() = S.rightCols<kFreeCols - kColAct>();
}

void Prediction::simulate_with_sensitivity_ad(const State& x, const Input& u, State& x_next, Sens& S) const {
  const double h = sample_time_s / substeps;
  State xs = x, k1, k2, k3, k4, xt;
  StateMatrix A;
  InputMatrix B;
  Sens dk1, dk2, dk3, dk4, St;
  S.setZero();
  S.leftCols<kNx>().setIdentity();
  for (int s = 0; s < substeps; ++s) {
    model->jacobians(xs, u, mp, env, k1, A, B);
    dk1.noalias() = A * S;
    dk1.rightCols<kNu>() += B;

    xt = xs + 0.5 * h * k1;
    St = S + 0.5 * h * dk1;
    model->jacobians(xt, u, mp, env, k2, A, B);
    dk2.noalias() = A * St;
    dk2.rightCols<kNu>() += B;

    xt = xs + 0.5 * h * k2;
    St = S + 0.5 * h * dk2;
    model->jacobians(xt, u, mp, env, k3, A, B);
    dk3.noalias() = A * St;
    dk3.rightCols<kNu>() += B;

    xt = xs + h * k3;
    St = S + h * dk3;
    model->jacobians(xt, u, mp, env, k4, A, B);
    dk4.noalias() = A * St;
    dk4.rightCols<kNu>() += B;

    xs += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    S += (h / 6.0) * (dk1 + 2.0 * dk2 + 2.0 * dk3 + dk4);
  }
  x_next = xs;
}

}  // namespace vtvl::nmpc
