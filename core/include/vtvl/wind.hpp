// MIL-F-8785C wind for a vehicle at height h above the ground: the wind-shear
// profile (sec. 3.7.3.3), Dryden continuous turbulence in its low-altitude form
// (sec. 3.7.2 / 3.7.2.3, Table I "Dryden form"), the discrete 1-cosine gust
// (sec. 3.7.4), and a WindModel combining them.
//
// Axes. The turbulence lives in the mean-wind axes: x horizontal along the mean
// wind (the direction it blows TOWARD), z down, y = z x x (to the right looking
// downwind). The rotary components use the spec's definitions in those axes,
// p = dw/dy, q = dw/dx, r = -dv/dx; the frozen field is convected downwind at
// V past a vehicle at rest, so d/dx = -(1/V) d/dt (a vehicle flying upwind
// through still air at V sees the same field; the spec's aircraft x points
// upwind, hence q and r here carry the opposite sign of the spec's H_q, H_r).
//
// Spectra (MIL-F-8785C, Omega in rad/m, one-sided, integral over [0, inf) =
// sigma^2):
//   Phi_u = sigma_u^2 (2 L_u/pi) / (1 + (L_u Omega)^2)
//   Phi_v = sigma_v^2 (L_v/pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2   (w alike)
//   Phi_p = sigma_w^2 / (L_w) 0.8 (pi L_w / (4 b))^(1/3) / (1 + (4 b Omega / pi)^2)
// and the temporal form Phi(omega) = Phi(Omega = omega/V) / V (Taylor). The
// shaping filters are the spec's H(s) times sqrt(pi), driven by unit-intensity
// white noise (E[n(t) n(t')] = delta(t - t')): then sigma^2 =
// (1/pi) int_0^inf |H|^2 d omega, as the spec's spectra demand.
#pragma once
#include <cstdint>
#include <random>

#include "vtvl/scenario.hpp"
#include "vtvl/types.hpp"

namespace vtvl {

constexpr double kFoot_m = 0.3048;  // international foot [m]

// ---------------------------------------------------------------- shear ----

// Mean wind speed of the logarithmic profile u = W_ref ln(h/z0) / ln(h_ref/z0)
// (MIL-F-8785C sec. 3.7.3.3, with h_ref in place of 20 ft); zero at and below
// z0 [m/s].
double shear_speed_m_s(const WindShear& shear, double height_m);

// The shear wind vector in NED (horizontal, blowing from from_direction_deg) [m/s].
Vec3 shear_wind_ned_m_s(const WindShear& shear, double height_m);

// Rotation from mean-wind axes (x downwind, y right, z down) to NED, for a
// wind blowing FROM `from_direction_rad` (clockwise from north).
Mat3 mean_wind_axes_to_ned(double from_direction_rad);

// ----------------------------------------------------------------- gust ----

// Discrete 1-cosine gust in NED (MIL-F-8785C sec. 3.7.4) at time t: per axis
// i, x = V_c (t - start), v_i = V_m,i/2 (1 - cos(pi x / d_m,i)) for
// 0 <= x <= d_m,i, V_m,i beyond, zero before the start [m/s]. Ignores `enabled`.
Vec3 gust_ned_m_s(const GustParams& gust, double t_s);

// --------------------------------------------------------------- Dryden ----

// Low-altitude scales (MIL-F-8785C sec. 3.7.2.3, h < 1000 ft, h in ft):
// sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
// L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2.
struct DrydenScales {
  double height_ft = 0;     // h used: floored at min_height_ft, capped at 1000 ft [ft]
  double sigma_u_m_s = 0;   // longitudinal intensity [m/s]
  double sigma_v_m_s = 0;   // lateral intensity [m/s]
  double sigma_w_m_s = 0;   // vertical intensity [m/s]
  double L_u_m = 0;         // longitudinal scale length [m]
  double L_v_m = 0;         // lateral scale length [m]
  double L_w_m = 0;         // vertical scale length [m]
};

// The scales at a height above ground [m].
DrydenScales dryden_low_altitude_scales(const DrydenParams& params, double height_m);

// One turbulence sample.
struct TurbulenceSample {
  Vec3 velocity_m_s = Vec3::Zero();  // (u, v, w) in mean-wind axes [m/s]
  Vec3 rates_rad_s = Vec3::Zero();   // (p, q, r) in mean-wind axes [rad/s]
};

// Standard normal deviates from std::mt19937_64 through Box-Muller written
// out here, so one seed gives the same bits with every standard library
// (std::normal_distribution's algorithm is implementation-defined).
class NormalSource {
 public:
  explicit NormalSource(std::uint64_t seed = 0) { reset(seed); }
  void reset(std::uint64_t seed);
  double next();  // one N(0, 1) deviate

 private:
  std::mt19937_64 engine_;  // uniform 64-bit source
  double spare_ = 0;        // the second deviate of the last Box-Muller pair
  bool has_spare_ = false;  // spare_ is unused
};

namespace detail {
// A linear shaping filter dx = A x dt + B dW (unit-intensity W) with its exact
// zero-order-hold discretisation x+ = Phi x + G xi, xi ~ N(0, I), G G' = Qd
// (Van Loan 1978). N = 1 or 3 (instantiated in wind_dryden.cpp).
template <int N>
struct ShapingFilter {
  using MatN = Eigen::Matrix<double, N, N>;
  using VecN = Eigen::Matrix<double, N, 1>;
  MatN A = MatN::Zero();    // continuous dynamics [1/s]
  VecN B = VecN::Zero();    // noise input
  MatN Phi = MatN::Zero();  // exp(A dt) [-]
  MatN G = MatN::Zero();    // a square root of the discrete noise covariance Qd
  VecN x = VecN::Zero();    // state

  void discretise(double dt_s);              // Phi, G for this A, B and dt
  void draw_stationary(NormalSource& rng);   // x ~ N(0, P), A P + P A' + B B' = 0
  void step(NormalSource& rng);              // x <- Phi x + G xi
};
}  // namespace detail

// Dryden turbulence (u, v, w, p, q, r) as the exact sampled values of the
// continuous shaping filters. The filters carry unit-variance processes whose
// time constants follow the scale lengths; the intensities multiply the
// outputs, so a changing height changes them at once while the state carries
// on. step() allocates nothing; the filters are re-discretised only when the
// (clamped) height or dt changes, so at a constant height below
// min_height_ft the step is a few small matrix-vector products.
class DrydenTurbulence {
 public:
  // Throws InputError for a non-positive convection speed or wingspan or a negative W20.
  explicit DrydenTurbulence(const DrydenParams& params, std::uint64_t seed = 0);

  // Restart the noise from `seed` and draw the filter states from their
  // stationary distribution (at the current height): no start-up transient.
  void reset(std::uint64_t seed);

  // Height above ground for the scales (until set: params.reference_height_m)
  // [m]; the current sample is rescaled to it at once.
  void set_height_m(double height_m);

  // Advance by dt > 0 (dt = 0 returns the current sample) and return the new sample.
  const TurbulenceSample& step(double dt_s);
  const TurbulenceSample& step(double dt_s, double height_m) {
    set_height_m(height_m);
    return step(dt_s);
  }

  const TurbulenceSample& current() const { return sample_; }  // the last sample
  const DrydenScales& scales() const { return scales_; }        // at the current height
  const DrydenParams& params() const { return params_; }

 private:
  void configure();      // filters' A, B for the current scales
  void update_output();  // sample_ from the states and scales

  DrydenParams params_;
  DrydenScales scales_;
  NormalSource rng_;
  detail::ShapingFilter<1> u_;   // u
  detail::ShapingFilter<3> vr_;  // v (states 0, 1) and r (state 2)
  detail::ShapingFilter<3> wq_;  // w (states 0, 1) and q (state 2)
  detail::ShapingFilter<1> p_;   // p
  Eigen::RowVector3d out_v_ = Eigen::RowVector3d::Zero();  // v = sigma_v out_v x_vr (unit-variance form)
  Eigen::RowVector3d out_w_ = Eigen::RowVector3d::Zero();  // w = sigma_w out_w x_wq
  double gain_u_ = 0;            // u = sigma_u gain_u x_u
  double gain_p_ = 0;            // p = sigma_w gain_p x_p [1/m]
  double discretised_dt_s_ = -1; // dt of the current Phi, G (-1: none) [s]
  bool dirty_ = true;            // A, B changed since the last discretisation
  TurbulenceSample sample_;
};

// ---------------------------------------------------------------- model ----

// The wind at one instant.
struct WindSample {
  Vec3 wind_ned_m_s = Vec3::Zero();        // total air velocity: shear + turbulence + gust, NED [m/s]
  Vec3 shear_ned_m_s = Vec3::Zero();       // mean (shear) wind, NED [m/s]
  Vec3 gust_ned_m_s = Vec3::Zero();        // discrete gust, NED [m/s]
  Vec3 turbulence_ned_m_s = Vec3::Zero();  // turbulence velocity, NED [m/s]
  Vec3 turbulence_wind_axes_m_s = Vec3::Zero();  // turbulence (u, v, w), mean-wind axes [m/s]
  Vec3 turbulence_rates_rad_s = Vec3::Zero();    // rotary turbulence (p, q, r), mean-wind axes [rad/s]
};

// Shear + Dryden + gust, with WindParams' enabled flags. Stepped in time:
// step(t, h) advances the turbulence from the last step's time to t (exact
// for any interval) at height h and returns the sample at t. evaluate(t, h)
// gives the shear and gust at (t, h) with the turbulence of the last step
// held, for the integrator's intermediate stages.
class WindModel {
 public:
  // Starts at t0 with the turbulence stationary at params.dryden.reference_height_m.
  explicit WindModel(const WindParams& params, std::uint64_t seed = 0, double t0_s = 0);

  // Turbulence restarted from `seed`, stationary at `height_m`, time set to t0.
  void reset(std::uint64_t seed, double t0_s, double height_m);
  void reset(std::uint64_t seed, double t0_s = 0) { reset(seed, t0_s, params_.dryden.reference_height_m); }
  const WindSample& step(double t_s, double height_m);  // t >= the last step's time
  WindSample evaluate(double t_s, double height_m) const;

  const WindSample& current() const { return sample_; }
  double time_s() const { return t_s_; }  // time of the last step [s]
  const Mat3& mean_wind_axes_to_ned() const { return R_wind_to_ned_; }
  const WindParams& params() const { return params_; }

 private:
  WindParams params_;
  Mat3 R_wind_to_ned_ = Mat3::Identity();  // mean-wind axes -> NED
  DrydenTurbulence turbulence_;
  double t_s_ = 0;                          // time of the last step [s]
  WindSample sample_;
};

}  // namespace vtvl
