// MIL-F-8785C Dryden turbulence, low-altitude form: scales, shaping filters,
// their exact discretisation and the seeded Gaussian source.
#include <algorithm>
#include <cmath>
#include <limits>

#include "vtvl/errors.hpp"
#include "vtvl/wind.hpp"

namespace vtvl {

// ------------------------------------------------------------ the noise ----

void NormalSource::reset(std::uint64_t seed) {
  engine_.seed(seed);
  spare_ = 0;
  has_spare_ = false;
}

// Box-Muller (1958): with U1 in (0, 1], U2 in [0, 1), sqrt(-2 ln U1) cos(2 pi U2)
// and sqrt(-2 ln U1) sin(2 pi U2) are independent N(0, 1). The uniforms take
// the top 53 bits of the 64-bit engine output, exactly representable.
double NormalSource::next() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  constexpr double k2pow53 = 1.0 / 9007199254740992.0;  // 2^-53
  const double u1 = (static_cast<double>(engine_() >> 11) + 1.0) * k2pow53;
  const double u2 = static_cast<double>(engine_() >> 11) * k2pow53;
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double th = 2.0 * kPi * u2;
  spare_ = r * std::sin(th);
  has_spare_ = true;
  return r * std::cos(th);
}

// ------------------------------------------------------------- scales ------

DrydenScales dryden_low_altitude_scales(const DrydenParams& p, double height_m) {
  DrydenScales s;
  // The low-altitude form holds below 1000 ft; the floor keeps L_w = h finite
  // near the ground, as the spec's "h" is the height above ground.
  s.height_ft = std::clamp(height_m / kFoot_m, p.min_height_ft, 1000.0);
  const double h = s.height_ft;
  const double d = 0.177 + 0.000823 * h;
  s.sigma_w_m_s = 0.1 * p.w20_m_s;                     // sigma_w = 0.1 W20
  s.sigma_u_m_s = s.sigma_w_m_s / std::pow(d, 0.4);    // sigma_u/sigma_w = 1/(0.177 + 0.000823 h)^0.4
  s.sigma_v_m_s = s.sigma_u_m_s;
  s.L_w_m = h * kFoot_m;                               // L_w = h
  s.L_u_m = h / std::pow(d, 1.2) * kFoot_m;            // L_u = h/(0.177 + 0.000823 h)^1.2
  s.L_v_m = s.L_u_m;
  return s;
}

// ----------------------------------------------------- linear algebra ------

namespace {

// exp(M) by scaling and squaring with the diagonal [6/6] Pade approximant
// (Moler & Van Loan 1978/2003, "Method 3"); ||M / 2^s||_inf <= 1/2 keeps the
// Pade error below 1e-16.
template <int M>
Eigen::Matrix<double, M, M> expm(const Eigen::Matrix<double, M, M>& a) {
  using Mat = Eigen::Matrix<double, M, M>;
  const double norm = a.cwiseAbs().rowwise().sum().maxCoeff();
  int s = 0;
  if (norm > 0.5) s = std::max(0, static_cast<int>(std::ceil(std::log2(norm / 0.5))));
  const Mat x = a / std::ldexp(1.0, s);
  constexpr double c[7] = {1.0, 1.0 / 2, 5.0 / 44, 1.0 / 66, 1.0 / 792, 1.0 / 15840, 1.0 / 665280};
  const Mat I = Mat::Identity();
  Mat xk = I;
  Mat num = c[0] * I, den = c[0] * I;
  for (int k = 1; k <= 6; ++k) {
    xk = xk * x;
    num += c[k] * xk;
    den += ((k % 2) ? -c[k] : c[k]) * xk;
  }
  Mat e = den.partialPivLu().solve(num);
  for (int k = 0; k < s; ++k) e = e * e;
  return e;
}

// A square root S S' = Q of a symmetric positive semi-definite Q (negative
// rounding-level eigenvalues are clamped to zero).
template <int N>
Eigen::Matrix<double, N, N> sqrt_psd(const Eigen::Matrix<double, N, N>& q) {
  using Mat = Eigen::Matrix<double, N, N>;
  const Mat sym = 0.5 * (q + q.transpose());
  Eigen::SelfAdjointEigenSolver<Mat> es(sym);
  const Eigen::Matrix<double, N, 1> sd = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return es.eigenvectors() * sd.asDiagonal();
}

}  // namespace

namespace detail {

// Van Loan (1978): exp([[-A, B B'], [0, A']] dt) = [[., Phi^-1 Qd], [0, Phi']],
// Qd = int_0^dt e^(A s) B B' e^(A' s) ds.
template <int N>
void ShapingFilter<N>::discretise(double dt_s) {
  Eigen::Matrix<double, 2 * N, 2 * N> m = Eigen::Matrix<double, 2 * N, 2 * N>::Zero();
  m.template topLeftCorner<N, N>() = -A * dt_s;
  m.template topRightCorner<N, N>() = B * B.transpose() * dt_s;
  m.template bottomRightCorner<N, N>() = A.transpose() * dt_s;
  const Eigen::Matrix<double, 2 * N, 2 * N> e = expm<2 * N>(m);
  Phi = e.template bottomRightCorner<N, N>().transpose();
  const MatN qd = Phi * e.template topRightCorner<N, N>();
  G = sqrt_psd<N>(qd);
}

// The continuous Lyapunov equation by its Kronecker form
// (I (x) A + A (x) I) vec(P) = -vec(B B') (column-major vec).
template <int N>
void ShapingFilter<N>::draw_stationary(NormalSource& rng) {
  Eigen::Matrix<double, N * N, N * N> k = Eigen::Matrix<double, N * N, N * N>::Zero();
  for (int i = 0; i < N; ++i) {
    k.template block<N, N>(i * N, i * N) += A;                          // I (x) A
    for (int j = 0; j < N; ++j) k.template block<N, N>(i * N, j * N) += A(i, j) * MatN::Identity();  // A (x) I
  }
  const MatN bb = B * B.transpose();
  const Eigen::Matrix<double, N * N, 1> rhs = -Eigen::Map<const Eigen::Matrix<double, N * N, 1>>(bb.data());
  const Eigen::Matrix<double, N * N, 1> vp = k.partialPivLu().solve(rhs);
  const MatN p = Eigen::Map<const MatN>(vp.data());
  const MatN s = sqrt_psd<N>(p);
  VecN xi;
  for (int i = 0; i < N; ++i) xi(i) = rng.next();
  x = s * xi;
}

template <int N>
void ShapingFilter<N>::step(NormalSource& rng) {
  VecN xi;
  for (int i = 0; i < N; ++i) xi(i) = rng.next();
  x = Phi * x + G * xi;
}

template struct ShapingFilter<1>;
template struct ShapingFilter<3>;

}  // namespace detail

// ---------------------------------------------------------- turbulence -----

DrydenTurbulence::DrydenTurbulence(const DrydenParams& params, std::uint64_t seed) : params_(params) {
  if (!(params_.convection_speed_m_s > 0))
    throw InputError("", "wind.dryden.convection_speed_m_s", "must be > 0 (the filters scale with it)");
  if (!(params_.wingspan_m > 0)) throw InputError("", "wind.dryden.wingspan_m", "must be > 0");
  if (!(params_.w20_m_s >= 0)) throw InputError("", "wind.dryden.w20_m_s", "must be >= 0");
  if (!(params_.min_height_ft > 0)) throw InputError("", "wind.dryden.min_height_ft", "must be > 0");
  scales_ = dryden_low_altitude_scales(params_, params_.reference_height_m);
  configure();
  reset(seed);
}

// The filters (unit-variance processes; see wind.hpp for the spectra):
//   u: sqrt(2 T_u) / (1 + T_u s),                 T_u = L_u / V
//   v: sqrt(T_v) (1 + sqrt(3) T_v s) / (1 + T_v s)^2 as the cascade
//      x1 = n / (1 + T s), x2 = x1 / (1 + T s), v = sqrt(T) (sqrt3 x1 + (1 - sqrt3) x2)
//   r: x3 = (dv/dt) / (1 + tau_r s), tau_r = 3 b / (pi V), r = -dv/dx = +x3 / V
//   w, q: as v, r with T_w = L_w / V, tau_q = 4 b / (pi V), q = dw/dx = -x3 / V
//   p: sqrt(0.8 pi / V) (pi / (4 b))^(1/6) / L_w^(1/3) / (1 + tau_p s), tau_p = 4 b / (pi V)
// (the spec's H times sqrt(pi) for unit-intensity noise; intensities applied at the output).
void DrydenTurbulence::configure() {
  const double V = params_.convection_speed_m_s;
  const double b = params_.wingspan_m;
  const double sqrt3 = std::sqrt(3.0);

  const double tu = scales_.L_u_m / V;
  u_.A(0, 0) = -1.0 / tu;
  u_.B(0) = 1.0 / tu;
  gain_u_ = std::sqrt(2.0 * tu);

  // Second-order Dryden cascade + the rotary low-pass fed by the output's rate.
  auto second_order = [&](detail::ShapingFilter<3>& f, Eigen::RowVector3d& out, double t, double tau) {
    const double k = std::sqrt(t);
    f.A.setZero();
    f.B.setZero();
    f.A(0, 0) = -1.0 / t;
    f.A(1, 0) = 1.0 / t;
    f.A(1, 1) = -1.0 / t;
    f.B(0) = 1.0 / t;
    out << k * sqrt3, k * (1.0 - sqrt3), 0.0;
    // d(out x)/dt = out A x + out B n; its low-pass is the third state.
    const Eigen::RowVector3d out_a = out * f.A;
    const double out_b = (out * f.B).value();
    f.A(2, 0) = out_a(0) / tau;
    f.A(2, 1) = out_a(1) / tau;
    f.A(2, 2) = -1.0 / tau;
    f.B(2) = out_b / tau;
  };
  second_order(vr_, out_v_, scales_.L_v_m / V, 3.0 * b / (kPi * V));
  second_order(wq_, out_w_, scales_.L_w_m / V, 4.0 * b / (kPi * V));

  const double tp = 4.0 * b / (kPi * V);
  p_.A(0, 0) = -1.0 / tp;
  p_.B(0) = 1.0 / tp;
  gain_p_ = std::sqrt(0.8 * kPi / V) * std::pow(kPi / (4.0 * b), 1.0 / 6.0) / std::cbrt(scales_.L_w_m);
  dirty_ = true;
}

void DrydenTurbulence::reset(std::uint64_t seed) {
  rng_.reset(seed);
  u_.draw_stationary(rng_);
  vr_.draw_stationary(rng_);
  wq_.draw_stationary(rng_);
  p_.draw_stationary(rng_);
  update_output();
}

void DrydenTurbulence::set_height_m(double height_m) {
  if (!std::isfinite(height_m)) throw InputError("", "height_m", "must be finite");
  const DrydenScales s = dryden_low_altitude_scales(params_, height_m);
  if (s.height_ft == scales_.height_ft) return;  // clamped: nothing changes
  scales_ = s;
  configure();
  update_output();
}

const TurbulenceSample& DrydenTurbulence::step(double dt_s) {
  if (!(dt_s >= 0) || !std::isfinite(dt_s)) throw InputError("", "dt_s", "must be finite and >= 0");
  if (dt_s == 0) return sample_;
  // A dt equal to the last one but for rounding (t_k+1 - t_k of a fixed-rate
  // clock) reuses Phi and G: the 1e-9 relative difference is far below the
  // model's accuracy and saves a re-discretisation per step.
  if (dirty_ || std::abs(dt_s - discretised_dt_s_) > 1e-9 * dt_s) {
    u_.discretise(dt_s);
    vr_.discretise(dt_s);
    wq_.discretise(dt_s);
    p_.discretise(dt_s);
    discretised_dt_s_ = dt_s;
    dirty_ = false;
  }
  // The draw order u, (v, r), (w, q), p is part of the seed's contract.
  u_.step(rng_);
  vr_.step(rng_);
  wq_.step(rng_);
  p_.step(rng_);
  update_output();
  return sample_;
}

void DrydenTurbulence::update_output() {
  const double V = params_.convection_speed_m_s;
  sample_.velocity_m_s = Vec3(scales_.sigma_u_m_s * gain_u_ * u_.x(0),  //
                              scales_.sigma_v_m_s * (out_v_ * vr_.x).value(),    //
                              scales_.sigma_w_m_s * (out_w_ * wq_.x).value());
  sample_.rates_rad_s = Vec3(scales_.sigma_w_m_s * gain_p_ * p_.x(0),  //
                             -scales_.sigma_w_m_s * wq_.x(2) / V,       //
                             scales_.sigma_v_m_s * vr_.x(2) / V);
}

}  // namespace vtvl
