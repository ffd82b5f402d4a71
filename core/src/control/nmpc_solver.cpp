// The NMPC solver: setup, the SQP loop with an l1-merit line search, the RTI
// split (prepare / feedback), and the safe command on failure.
#include <algorithm>
#include <cmath>
#include <string>

#include "control/nmpc_workspace.hpp"
#include "vtvl/errors.hpp"

namespace vtvl {

using nmpc::kInf;

void Nmpc::Impl::setup(const VehicleParams& vehicle, const NmpcSettings& settings, const Reference* ref) {
  ready = false;
  settings.validate(vehicle);
  s = settings;
  model = std::make_unique<VehicleModel>(vehicle, s.prediction_gravity_m_s2, /*drag=*/false);
  pred.model = model.get();
  pred.sample_time_s = s.sample_time_s;
  pred.substeps = s.rk4_substeps;
  default_mass_kg = model->mass_properties(vehicle.fuel_initial_kg).mass_kg;
  set_mass(default_mass_kg);
  lay.setup(s, pred);
  if (condensed()) cond.setup(lay, s);
  play_on = s.prediction_backlash;
  play_hw = s.prediction_backlash_half_width_rad;
  play_eps = s.prediction_backlash_smoothing * play_hw;
  p0.setZero();
  V.setZero(kNu, lay.nb);
  Vt.setZero(kNu, lay.nb);
  Vd.setZero(3, lay.nb * lay.nb);
  Bg.assign(play_on ? s.horizon : 0, nmpc::PlayB::Zero());
  cond.play_B = play_on ? &Bg : nullptr;
  cond.play_D = play_on ? &Vd : nullptr;

  umin << -s.gimbal_abs_max_rad, s.throttle_min;
  umax << s.gimbal_abs_max_rad, s.throttle_max;
  rate_step = s.gimbal_rate_abs_max_rad_s * s.sample_time_s;
  qy << s.weights.omega, s.weights.position, s.weights.velocity;
  ru << s.weights.input_gimbal, s.weights.input_throttle;
  rdu << s.weights.rate_gimbal, s.weights.rate_throttle;

  const int N = lay.N, n = lay.n, m = lay.m;
  R.setZero(kNy, N);
  X.setZero(kNx, N + 1);
  U.setZero(kNu, lay.nb);
  Xt.setZero(kNx, N + 1);
  Ut.setZero(kNu, lay.nb);
  Xplan.setZero(kNx, N + 1);
  Uplan.setZero(kNu, N);
  D.setZero(kNx, N);
  S.assign(N, nmpc::Sens::Zero());
  dz.setZero(n);
  ys.setZero(m);
  y.setZero(m);
  yplan.setZero(m);
  q.setZero(n);
  grad.setZero(n);
  l.setZero(m);
  u.setZero(m);
  Adz.setZero(m);
  sol.x.setZero(kNx, N + 1);
  sol.u.setZero(kNu, N);
  sol.y.setZero(kNy, N + 1);
  sol.reference.setZero(kNy, N);
  sol.slack = 0;

  // A first QP at hover gives the solver realistic values for its analysis.
  xhat = model->hover_state(default_mass_kg);
  uprev = uref;
  initial_guess(false);
  linearise();
  build_vectors();
  if (condensed()) {
    cond.condense_vectors(lay, S, D, q, l, u);
    qp.setup(cond.P, cond.q, cond.A, cond.l, cond.u, s.qp);
  } else {
    qp.setup(lay.P, q, lay.A, l, u, s.qp);
  }

  has_reference = ref != nullptr;
  if (ref) reference = *ref;
  dims = NmpcDims{};
  dims.horizon = N;
  dims.blocks = lay.nb;
  const SparseMat& qpA = condensed() ? cond.A : lay.A;
  const SparseMat& qpP = condensed() ? cond.P : lay.P;
  qp_x0.setZero(qpP.cols());
  dims.num_variables = static_cast<int>(qpP.cols());
  dims.num_constraints = static_cast<int>(qpA.rows());
  dims.a_nonzeros = static_cast<int>(qpA.nonZeros());
  dims.p_nonzeros = static_cast<int>(qpP.nonZeros());
  info = NmpcInfo{};
  plan_valid = false;
  prepared = false;
  shifted = false;
  ready = true;
}

double Nmpc::Impl::seconds_since_start() const {
  return std::chrono::duration<double>(Clock::now() - t_start).count();
}

bool Nmpc::Impl::check_inputs(const State& x0, const Input& u_prev, double m) const {
  return x0.allFinite() && u_prev.allFinite() && std::isfinite(m) && m > 0 && R.allFinite() && p0.allFinite();
}

void Nmpc::Impl::trial_point(const VecX& dz, double alpha) {
  for (int k = 0; k <= lay.N; ++k) Xt.col(k) = X.col(k) + alpha * dz.segment<kNx>(lay.x_off[k]);
  for (int b = 0; b < lay.nb; ++b) Ut.col(b) = U.col(b) + alpha * dz.segment<kNu>(lay.u_off[b]);
  epst = eps + alpha * dz(lay.eps_off);
}

double Nmpc::Impl::line_search(const VecX& dz, const VecX& ymult) {
  multiply_A(dz, Adz);
  double lin0 = 0, nl0 = 0;
  for (int i = 0; i < lay.m; ++i) {
    const double v = std::max(0.0, std::max(l(i), -u(i)));
    if (lay.row_nonlinear[i]) nl0 += v;
    else lin0 += v;
  }
  merit_mu = std::max(merit_mu, 1.01 * ymult.lpNorm<Eigen::Infinity>() + 1e-8);
  const double phi0 = cost(X, U, eps) + merit_mu * (lin0 + nl0);
  const double dphi = q.dot(dz) - merit_mu * (lin0 + nl0);
  double alpha = 1.0;
  trial_point(dz, alpha);
  if (dphi < 0) {
    State xn;
    for (;;) {
      double lin = 0, nl = 0;
      for (int i = 0; i < lay.m; ++i) {
        if (lay.row_nonlinear[i]) continue;
        const double a = alpha * Adz(i);
        lin += std::max(0.0, std::max(l(i) - a, a - u(i)));
      }
      effective_inputs(Ut, Vt, false);
      for (int k = 0; k < lay.N; ++k) {
        pred.simulate(Xt.col(k), Vt.col(lay.block_of[k]), xn);
        nl += (xn - Xt.col(k + 1)).lpNorm<1>();
      }
      const double phi = cost(Xt, Ut, epst) + merit_mu * (lin + nl);
      if (phi <= phi0 + s.armijo * alpha * dphi + 1e-12 * (1.0 + std::abs(phi0))) break;
      if (alpha * s.backtrack < s.step_min) break;  // take the smallest step rather than stall
      alpha *= s.backtrack;
      trial_point(dz, alpha);
    }
  }
  X = Xt;
  U = Ut;
  eps = epst;
  y += alpha * (ymult - y);
  return alpha;
}

QpStatus Nmpc::Impl::solve_qp() {
  if (condensed()) {
    cond.condense_vectors(lay, S, D, q, l, u);
    if (!qp.update_values(cond.P.valuePtr(), cond.q.data(), cond.A.valuePtr(), cond.l.data(), cond.u.data()))
      return QpStatus::invalid_input;
  } else if (!qp.update_values(nullptr, q.data(), lay.A.valuePtr(), l.data(), u.data())) {
    return QpStatus::invalid_input;
  }
  // Warm start from the iterate's multipliers (dz = 0): the QP's rows are the
  // NLP's, so its active set and multipliers are close to the last ones.
  const double* y0 = condensed() ? y.data() + cond.row_offset : y.data();
  const double shift = s.qp_warm_start_shift;
  const bool warm = qp_warm && shift > 0;
  const QpStatus qs = warm ? qp.solve_warm(qp_x0.data(), y0, shift) : qp.solve();
  if (warm && !qp.info().warm_started) ++info.qp_warm_fallbacks;
  info.last_qp_status = qs;
  info.qp_iterations += qp.info().iterations;
  if (qs != QpStatus::solved) return qs;
  if (condensed()) {
    cond.expand(lay, S, q, qp.solution().x, qp.solution().y, dz, ys);
  } else {
    dz = qp.solution().x;
    ys = qp.solution().y;
  }
  return qs;
}

NmpcStatus Nmpc::Impl::solve_sqp() {
  merit_mu = 0;
  for (int it = 0;; ++it) {
    const auto t0 = Clock::now();
    linearise();
    info.preparation_time_s += std::chrono::duration<double>(Clock::now() - t0).count();
    build_vectors();
    double stat, primal, comp;
    kkt_residual(y, stat, primal, comp);
    info.stationarity = stat;
    info.constraint_violation = primal;
    info.kkt_residual = std::max(stat, std::max(primal, comp));
    if (info.kkt_residual <= s.tolerance) return NmpcStatus::solved;
    if (it >= s.max_sqp_iterations) return NmpcStatus::max_iterations;
    if (it > 0 && s.max_solve_time_s > 0 && seconds_since_start() >= s.max_solve_time_s)
      return NmpcStatus::time_limit;
    if (solve_qp() != QpStatus::solved) return NmpcStatus::qp_failed;
    ++info.sqp_iterations;
    info.step_length = line_search(dz, ys);
    qp_warm = true;
  }
}

NmpcStatus Nmpc::Impl::solve_rti() {
  build_vectors();
  double stat, primal, comp;
  kkt_residual(y, stat, primal, comp);  // at the linearisation point
  info.stationarity = stat;
  info.constraint_violation = primal;
  info.kkt_residual = std::max(stat, std::max(primal, comp));
  if (solve_qp() != QpStatus::solved) return NmpcStatus::qp_failed;
  info.sqp_iterations = 1;
  trial_point(dz, 1.0);
  X = Xt;
  U = Ut;
  eps = epst;
  y = ys;
  info.step_length = 1.0;
  return NmpcStatus::rti_step;
}

void Nmpc::Impl::prepare(double t_s, double m, const State* x0) {
  const auto t0 = Clock::now();
  if (!shifted) shift_plan();
  shifted = true;
  prepared = false;
  if (!(std::isfinite(m) && m > 0)) return;
  set_mass(m);
  if (has_reference && std::isfinite(t_s)) set_reference(t_s);
  if (x0 != nullptr) {
    xhat = *x0;
  } else if (plan_valid && s.warm_start) {
    xhat = Xplan.col(0);  // the predicted state at the next sample
  } else {
    return;  // cold start needs the estimate: done in feedback
  }
  if (!xhat.allFinite()) return;
  initial_guess(s.warm_start);
  linearise();
  prepared = true;
  prep_time_s = std::chrono::duration<double>(Clock::now() - t0).count();
}

NmpcStatus Nmpc::Impl::run(const State& x0, const Input& u_prev, double m, Input& u_out) {
  if (!shifted) shift_plan();
  shifted = true;
  NmpcStatus st;
  if (!check_inputs(x0, u_prev, m)) {
    st = NmpcStatus::invalid_input;
  } else {
    uprev = u_prev.cwiseMax(umin).cwiseMin(umax);
    if (s.method == NmpcMethod::sqp) {
      xhat = x0;
      set_mass(m);
      initial_guess(s.warm_start);
      st = solve_sqp();
      info.feedback_time_s = seconds_since_start() - info.preparation_time_s;
    } else {
      if (!prepared) {
        prep_time_s = 0;
        prepare(NAN, m, &x0);
      }
      info.preparation_time_s = prep_time_s;
      const auto t0 = Clock::now();
      xhat = x0;
      st = prepared ? solve_rti() : NmpcStatus::invalid_input;
      info.feedback_time_s = std::chrono::duration<double>(Clock::now() - t0).count();
    }
  }
  prepared = false;
  shifted = false;
  finish(st, u_out, u_prev, m);
  return st;
}

void Nmpc::Impl::finish(NmpcStatus st, Input& u_out, const Input& u_prev, double m) {
  Input cmd;
  bool opt = is_optimized(st);
  if (opt) {
    cmd = U.col(0);
    if (!cmd.allFinite() || !X.allFinite() || !std::isfinite(eps)) {
      st = NmpcStatus::qp_failed;
      opt = false;
    }
  }
  if (opt) {
    Xplan = X;
    for (int k = 0; k < lay.N; ++k) Uplan.col(k) = U.col(lay.block_of[k]);
    eps_plan = eps;
    yplan = y;
    plan_valid = true;
    info.command_source = NmpcCommandSource::optimized;
    info.cost = cost(X, U, eps);
    info.slack = eps;
    sol.x = X;
    sol.u = Uplan;
    for (int k = 0; k <= lay.N; ++k) sol.y.col(k) = X.col(k).segment<kNy>(ix::omega);
    sol.reference = R;
    sol.slack = eps;
  } else if (plan_valid && Uplan.col(0).allFinite()) {
    cmd = Uplan.col(0);
    info.command_source = NmpcCommandSource::shifted_plan;
  } else {
    const double mh = (std::isfinite(m) && m > 0) ? m : mass_kg;
    cmd << 0, 0, 0, model->hover_trim(mh).throttle_ratio;
    info.command_source = NmpcCommandSource::hover_trim;
  }
  cmd = cmd.cwiseMax(umin).cwiseMin(umax);
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(u_prev(i))) continue;
    const double up = std::min(umax(i), std::max(umin(i), u_prev(i)));
    cmd(i) = std::min(up + rate_step(i), std::max(up - rate_step(i), cmd(i)));
  }
  if (!cmd.allFinite()) cmd << 0, 0, 0, std::min(umax(3), std::max(umin(3), uref(3)));
  if (!cmd.allFinite()) cmd << 0, 0, 0, umin(3);
  u_out = cmd;
  info.status = st;
  info.solve_time_s = seconds_since_start();
}

// ---- public interface ----

Nmpc::Nmpc() : impl_(std::make_unique<Impl>()) {}
Nmpc::~Nmpc() = default;

void Nmpc::setup(const VehicleParams& vehicle, const NmpcSettings& settings, const Reference* reference) {
  impl_->setup(vehicle, settings, reference);
}

namespace {
NmpcStatus not_setup(NmpcInfo& info, Input& u_out) {
  info = NmpcInfo{};
  info.status = NmpcStatus::not_setup;
  u_out << 0, 0, 0, NmpcSettings{}.throttle_min;
  return info.status;
}
}  // namespace

NmpcStatus Nmpc::step(double t_s, const State& x0, const Input& u_prev, double mass_kg, Input& u_out) {
  Impl& w = *impl_;
  if (!w.ready) return not_setup(w.info, u_out);
  if (!w.has_reference)
    throw InputError("<nmpc>", "reference", "no scenario reference given to setup(); use step_with_reference()");
  w.t_start = Impl::Clock::now();
  w.info = NmpcInfo{};
  if (std::isfinite(t_s)) {
    w.set_reference(t_s);
  } else {
    w.R.setConstant(NAN);
  }
  return w.run(x0, u_prev, mass_kg, u_out);
}

NmpcStatus Nmpc::step_with_reference(const State& x0, const Input& u_prev, double mass_kg,
                                     const Eigen::Ref<const MatX>& reference, Input& u_out) {
  Impl& w = *impl_;
  if (!w.ready) return not_setup(w.info, u_out);
  if (reference.rows() != kNy || reference.cols() != w.lay.N)
    throw InputError("<nmpc>", "reference", "must be ny x N (9 x " + std::to_string(w.lay.N) + ")");
  w.t_start = Impl::Clock::now();
  w.info = NmpcInfo{};
  w.R = reference;
  return w.run(x0, u_prev, mass_kg, u_out);
}

void Nmpc::prepare(double t_s, double mass_kg) {
  Impl& w = *impl_;
  if (!w.ready) return;
  w.prep_time_s = 0;
  w.prepare(t_s, mass_kg, nullptr);
}

NmpcStatus Nmpc::feedback(const State& x0, const Input& u_prev, Input& u_out) {
  Impl& w = *impl_;
  if (!w.ready) return not_setup(w.info, u_out);
  w.t_start = Impl::Clock::now();
  w.info = NmpcInfo{};
  return w.run(x0, u_prev, w.mass_kg, u_out);
}

void Nmpc::set_disturbance(const Vec3& force_ned_N, const Vec3& moment_body_Nm) {
  impl_->pred.env.force_disturbance_ned_N = force_ned_N;
  impl_->pred.env.moment_disturbance_body_Nm = moment_body_Nm;
}

void Nmpc::set_play(const Vec3& play_rad) { impl_->p0 = play_rad; }

void Nmpc::set_reference(const Reference& reference) {
  impl_->reference = reference;
  impl_->has_reference = true;
}

void Nmpc::reset() {
  impl_->plan_valid = false;
  impl_->prepared = false;
  impl_->shifted = false;
}

const NmpcDims& Nmpc::dims() const { return impl_->dims; }
const NmpcSettings& Nmpc::settings() const { return impl_->s; }
const NmpcSolution& Nmpc::solution() const { return impl_->sol; }
const NmpcInfo& Nmpc::info() const { return impl_->info; }
bool Nmpc::is_setup() const { return impl_->ready; }

}  // namespace vtvl
