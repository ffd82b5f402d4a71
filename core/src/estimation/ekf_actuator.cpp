// The EKF's actuator process model (see ekf_actuator.hpp).
#include "estimation/ekf_actuator.hpp"

#include <algorithm>
#include <cmath>

#include "estimation/ekf_math.hpp"
#include "vtvl/throttle_map.hpp"

namespace vtvl::ekf_detail {

void ActuatorModel::setup(const ActuatorParams& p) {
  p_ = p;
  ef_h_ = std::exp(-p_.h_nominal_s / p_.filter_tau_s);
  em_h_ = 1.0 - std::exp(-p_.h_nominal_s / std::max(p_.motor_tau_s, 1e-6));
  for (int i = 0; i < 3; ++i) {
    discretise(i, p_.h_nominal_s, phi_h_[i], gamma_h_[i]);
    phi_step_[i] = Mat4::Identity();
    for (int k = 0; k < p_.substeps; ++k) phi_step_[i] = (phi_h_[i] * phi_step_[i]).eval();
  }
}

void ActuatorModel::discretise(int i, double h, Mat4& Phi, Vec4& Gamma) const {
  // Augmented [A B; 0 0] over [gimbal, rate, flex, flex rate | play].
  Eigen::Matrix<double, 5, 5> A = Eigen::Matrix<double, 5, 5>::Zero();
  const double wn = p_.servo_wn_rad_s(i), z = p_.servo_zeta(i);
  A(0, 1) = 1;
  A(1, 0) = -wn * wn;
  A(1, 1) = -2 * z * wn;
  A(1, 4) = wn * wn;  // eq. 10: driven by the gimbal side of the play
  if (p_.compliance) {
    const double wc = p_.flex_wn_rad_s, zc = p_.flex_zeta;
    A(2, 3) = 1;
    A(3, 0) = wc * wc;
    A(3, 2) = -wc * wc;
    A(3, 3) = -2 * zc * wc;
  }
  const Eigen::Matrix<double, 5, 5> E = expm<5>(Eigen::Matrix<double, 5, 5>(A * h));
  Phi = E.topLeftCorner<4, 4>();
  Gamma = E.topRightCorner<4, 1>();
}

double ActuatorModel::sigma(double xi) const { return effective_throttle(p_.ke, xi); }

double ActuatorModel::sigma_slope(double xi) const { return effective_throttle_slope(p_.ke, xi); }

void ActuatorModel::propagate(ActuatorState& s, double dt, const Input& u_raw) const {
  if (!(dt > 0)) return;
  // The plant clamps the commands before its filter.
  Input u;
  for (int i = 0; i < 3; ++i) u(i) = std::clamp(u_raw(i), -p_.motor_travel_limits_rad(i), p_.motor_travel_limits_rad(i));
  u(3) = std::clamp(u_raw(3), 0.0, 1.0);

  const int n = std::max(1, static_cast<int>(std::ceil(dt / p_.h_nominal_s - 1e-6)));
  const double h = dt / n;
  const bool nominal = std::abs(h - p_.h_nominal_s) <= 1e-9 * p_.h_nominal_s;
  const double ef = nominal ? ef_h_ : std::exp(-h / p_.filter_tau_s);
  const double em = !p_.motor ? 1.0 : (nominal ? em_h_ : 1.0 - std::exp(-h / std::max(p_.motor_tau_s, 1e-6)));

  for (int i = 0; i < 3; ++i) {
    Mat4 Phi_h;
    Vec4 Gam_h;
    if (nominal) {
      Phi_h = phi_h_[i];
      Gam_h = gamma_h_[i];
    } else {
      discretise(i, h, Phi_h, Gam_h);
    }
    Vec5& x = s.axis[i];
    // Composite Jacobian of the substeps: [[a, 0], [gamma, Phi]].
    double a_tot = 1.0;
    Vec4 g_tot = Vec4::Zero();
    const bool step_known = nominal && n == p_.substeps;
    Mat4 Phi_tot = step_known ? phi_step_[i] : Mat4::Identity();
    const double hw = p_.half_width_rad(i), eps = p_.eps_rad;
    for (int k = 0; k < n; ++k) {
      const double c0 = s.cmd(i);
      const double c1 = u(i) + (c0 - u(i)) * ef;  // exact first-order filter
      s.cmd(i) = c1;
      double m1;
      if (p_.motor) {
        double dm = (0.5 * (c0 + c1) - s.motor(i)) * em;
        if (p_.motor_rate_limit_rad_s > 0) {
          const double lim = p_.motor_rate_limit_rad_s * h;
          dm = std::clamp(dm, -lim, lim);
        }
        m1 = s.motor(i) + dm;
      } else {
        m1 = c1;
      }
      s.motor(i) = m1;
      const double p0 = x(0);
      double p1, a;
      if (p_.backlash) {
        double sp_lo, sl_lo, sp_hi, sl_hi;
        softplus_slope(m1 - hw - p0, eps, sp_lo, sl_lo);
        softplus_slope(p0 - m1 - hw, eps, sp_hi, sl_hi);
        // The mean takes the exact play (as the plant's projection); only the
        // Jacobian uses the smooth one (the soft clamp's mean would creep).
        (void)sp_lo;
        (void)sp_hi;
        p1 = std::clamp(p0, m1 - hw, m1 + hw);
        a = 1.0 - sl_lo - sl_hi;
      } else {
        p1 = m1;
        a = 0.0;
      }
      const Vec4 chain = x.tail<4>();
      x.tail<4>() = Phi_h * chain + Gam_h * (0.5 * (p0 + p1));
      x(0) = p1;
      const Vec4 gam = Gam_h * (0.5 * (1.0 + a));
      g_tot = (gam * a_tot + Phi_h * g_tot).eval();
      if (!step_known) Phi_tot = (Phi_h * Phi_tot).eval();
      a_tot *= a;
    }
    if (!p_.compliance) {
      // Inactive flex: the thrust axis is the gimbal (kept for display only).
      x(3) = x(1);
      x(4) = x(2);
    }
    Mat5 F = Mat5::Zero();
    F(0, 0) = a_tot;
    F.block<4, 1>(1, 0) = g_tot;
    F.block<4, 4>(1, 1) = Phi_tot;
    if (!p_.compliance) {
      F.block<2, 5>(3, 0).setZero();
      F(3, 3) = F(4, 4) = 1.0;  // inactive states keep their variance
    }
    Mat5 Q = (p_.q_axis * dt).asDiagonal();
    if (!p_.compliance) Q(4, 4) = 0;
    s.P_axis[i] = (F * s.P_axis[i] * F.transpose() + Q).eval();
  }

  // Throttle: exact filter, then eqs. 4-5 by Heun steps of at most one
  // nominal IMU interval (the slowest pole is ~1/kc); Jacobian to second order.
  const double xi0 = s.throttle(0);
  Eigen::Matrix2d A;
  A << 0, 1, -p_.kc * sigma_slope(xi0), -p_.kc;
  const int nt = std::max(1, static_cast<int>(std::ceil(dt / (p_.h_nominal_s * p_.substeps) - 1e-6)));
  const double ht = dt / nt;
  const double eft = std::exp(-ht / p_.filter_tau_s);
  auto f = [&](const Vec2& x, double c) { return Vec2(x(1), p_.kc * (c - sigma(x(0))) - p_.kc * x(1)); };
  for (int k = 0; k < nt; ++k) {
    const double c0 = s.cmd(3);
    const double c1 = u(3) + (c0 - u(3)) * eft;
    // Mean of the filtered command over the step (exact for the first-order filter).
    const double c_mean = u(3) + (c0 - u(3)) * (1.0 - eft) * p_.filter_tau_s / ht;
    s.cmd(3) = c1;
    const Vec2 k1 = f(s.throttle, c_mean);
    const Vec2 k2 = f(s.throttle + ht * k1, c_mean);
    s.throttle += 0.5 * ht * (k1 + k2);
  }
  const Eigen::Matrix2d Ad = A * dt;
  const Eigen::Matrix2d F = Eigen::Matrix2d::Identity() + Ad + 0.5 * Ad * Ad;
  Eigen::Matrix2d Q = Eigen::Matrix2d::Zero();
  Q(1, 1) = p_.q_throttle_rate * dt;
  s.P_throttle = (F * s.P_throttle * F.transpose() + Q).eval();
}

}  // namespace vtvl::ekf_detail
