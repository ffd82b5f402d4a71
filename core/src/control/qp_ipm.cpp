// Mehrotra predictor-corrector primal-dual interior-point method (see qp_ipm.hpp).
#include "control/qp_ipm.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vtvl::qp {

namespace {
double inf_norm(const std::vector<double>& v) {
  double r = 0.0;
  for (double a : v) r = std::max(r, std::abs(a));
  return r;
}
bool all_finite(const std::vector<double>& v) {
  for (double a : v)
    if (!std::isfinite(a)) return false;
  return true;
}
}  // namespace

void Ipm::setup(const QpData* d, KktMatrix* K, KktFactorisation* backend, const QpSettings* settings) {
  d_ = d;
  K_ = K;
  kkt_ = backend;
  set_ = settings;
  n_ = d->n;
  m_ = d->m;
  for (auto* v : {&x_, &dx_, &rd_, &px_, &aty_, &cert_n_, &pdiag_}) v->assign(n_, 0.0);
  for (auto* v : {&y_, &sl_, &su_, &zl_, &zu_, &dy_, &dsl_, &dsu_, &dzl_, &dzu_, &asl_, &asu_, &azl_, &azu_, &rpl_,
                  &rpu_, &ax_, &adx_, &winv_, &cert_m_})
    v->assign(m_, 0.0);
  for (auto* v : {&rhs_, &sol_, &res_, &best_, &tmp_, &reg_}) v->assign(n_ + m_, 0.0);
}

// The parts of K fixed during a solve: P and A (free rows zeroed). Keeps the
// (1,1) diagonal without regularisation for fill_kkt.
void Ipm::fill_kkt_constant() {
  std::vector<double>& val = K_->val;
  std::fill(val.begin(), val.end(), 0.0);
  for (size_t k = 0; k < d_->p_val.size(); ++k) {
    val[K_->p_upper[k]] += d_->p_val[k];
    if (K_->p_lower[k] != K_->p_upper[k]) val[K_->p_lower[k]] += d_->p_val[k];
  }
  for (int j = 0; j < n_; ++j) {
    for (int k = d_->a_colptr[j]; k < d_->a_colptr[j + 1]; ++k) {
      const double v = d_->type[d_->a_rowind[k]] == RowType::free ? 0.0 : d_->a_val[k];
      val[K_->a_lower[k]] += v;
      val[K_->a_upper[k]] += v;
    }
    pdiag_[j] = val[K_->diag[j]];
  }
}

// Regularised KKT values: the diagonal over fill_kkt_constant's part.
// initial: W = I on inequality rows (least-squares start).
void Ipm::fill_kkt(bool initial) {
  std::vector<double>& val = K_->val;
  for (int j = 0; j < n_; ++j) {
    val[K_->diag[j]] = pdiag_[j] + rho_;
    reg_[j] = rho_;
  }
  for (int i = 0; i < m_; ++i) {
    const int p = K_->diag[n_ + i];
    switch (d_->type[i]) {
      case RowType::free:
        val[p] = -1.0;
        reg_[n_ + i] = 0.0;
        break;
      case RowType::equality:
        val[p] = -delta_;
        reg_[n_ + i] = -delta_;
        break;
      default:
        val[p] = -(initial ? 1.0 : 1.0 / winv_[i]) - delta_;
        reg_[n_ + i] = -delta_;
        break;
    }
  }
}

bool Ipm::factor(bool initial) {
  for (;;) {
    fill_kkt(initial);
    last_factor_ = kkt_->factor(*K_);
    if (last_factor_.ok()) return true;
    if (rho_ >= set_->reg_max && delta_ >= set_->reg_max) return false;
    rho_ = std::min(set_->reg_max, rho_ * 10.0);
    delta_ = std::min(set_->reg_max, delta_ * 10.0);
  }
}

// sol_ = K^{-1} rhs_, refined against K without the regularisation reg_.
void Ipm::solve_refined() {
  const int dim = n_ + m_;
  std::copy(rhs_.begin(), rhs_.end(), sol_.begin());
  kkt_->solve(sol_.data());
  const double rhs_norm = inf_norm(rhs_);
  double best_res = -1.0;
  for (int it = 0; it <= set_->refine_steps; ++it) {
    K_->multiply(sol_.data(), res_.data());
    double r = 0.0;
    for (int k = 0; k < dim; ++k) {
      res_[k] = rhs_[k] - (res_[k] - reg_[k] * sol_[k]);
      r = std::max(r, std::abs(res_[k]));
    }
    if (!std::isfinite(r)) break;
    if (best_res >= 0.0 && r >= best_res) {
      std::copy(best_.begin(), best_.end(), sol_.begin());
      return;
    }
    best_res = r;
    if (r <= set_->refine_tol * (1.0 + rhs_norm) || it == set_->refine_steps) return;
    std::copy(sol_.begin(), sol_.end(), best_.begin());
    kkt_->solve(res_.data());
    for (int k = 0; k < dim; ++k) sol_[k] += res_[k];
  }
  if (best_res >= 0.0) std::copy(best_.begin(), best_.end(), sol_.begin());
}

void Ipm::initial_point() {
  fill_kkt_constant();
  rho_ = set_->reg_primal;
  delta_ = set_->reg_dual;
  for (int j = 0; j < n_; ++j) rhs_[j] = -d_->q[j];
  for (int i = 0; i < m_; ++i) {
    double t = 0.0;
    switch (d_->type[i]) {
      case RowType::free: t = 0.0; break;
      case RowType::equality:
      case RowType::lower: t = d_->l[i]; break;
      case RowType::upper: t = d_->u[i]; break;
      case RowType::both: t = 0.5 * (d_->l[i] + d_->u[i]); break;
    }
    rhs_[n_ + i] = t;
  }
  if (!factor(true)) {
    std::fill(x_.begin(), x_.end(), 0.0);
  } else {
    solve_refined();
    std::copy(sol_.begin(), sol_.begin() + n_, x_.begin());
  }
  // Mehrotra's heuristic: slacks from Ax, multipliers from the
  // least-squares residual, shifted into the interior and balanced.
  d_->a_mul(x_.data(), ax_.data());
  double s_min = 0.0, z_min = 0.0;
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    const double v = sol_[n_ + i];
    sl_[i] = su_[i] = zl_[i] = zu_[i] = 0.0;
    if (has_lower(t)) {
      sl_[i] = ax_[i] - d_->l[i];
      zl_[i] = -v;
      s_min = std::min(s_min, sl_[i]);
      z_min = std::min(z_min, zl_[i]);
    }
    if (has_upper(t)) {
      su_[i] = d_->u[i] - ax_[i];
      zu_[i] = v;
      s_min = std::min(s_min, su_[i]);
      z_min = std::min(z_min, zu_[i]);
    }
  }
  const double ds0 = std::max(-1.5 * s_min, 0.0), dz0 = std::max(-1.5 * z_min, 0.0);
  double sz = 0.0, s_sum = 0.0, z_sum = 0.0;
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    if (has_lower(t)) {
      sl_[i] += ds0;
      zl_[i] += dz0;
      sz += sl_[i] * zl_[i];
      s_sum += sl_[i];
      z_sum += zl_[i];
    }
    if (has_upper(t)) {
      su_[i] += ds0;
      zu_[i] += dz0;
      sz += su_[i] * zu_[i];
      s_sum += su_[i];
      z_sum += zu_[i];
    }
  }
  const double ds1 = z_sum > 0.0 ? 0.5 * sz / z_sum : 0.0, dz1 = s_sum > 0.0 ? 0.5 * sz / s_sum : 0.0;
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    if (has_lower(t)) {
      sl_[i] = std::max(sl_[i] + ds1, 1e-4);
      zl_[i] = std::max(zl_[i] + dz1, 1e-4);
    }
    if (has_upper(t)) {
      su_[i] = std::max(su_[i] + ds1, 1e-4);
      zu_[i] = std::max(zu_[i] + dz1, 1e-4);
    }
    y_[i] = t == RowType::equality ? sol_[n_ + i] : zu_[i] - zl_[i];
  }
}

void Ipm::residuals() {
  d_->p_mul(x_.data(), px_.data());
  d_->a_mul(x_.data(), ax_.data());
  d_->at_mul(y_.data(), aty_.data());
  for (int j = 0; j < n_; ++j) rd_[j] = px_[j] + d_->q[j] + aty_[j];
  double comp = 0.0;
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    rpl_[i] = rpu_[i] = 0.0;
    if (t == RowType::equality) rpl_[i] = ax_[i] - d_->l[i];
    if (has_lower(t)) {
      rpl_[i] = ax_[i] - sl_[i] - d_->l[i];
      comp += sl_[i] * zl_[i];
    }
    if (has_upper(t)) {
      rpu_[i] = ax_[i] + su_[i] - d_->u[i];
      comp += su_[i] * zu_[i];
    }
  }
  mu_ = n_pairs_ > 0 ? comp / n_pairs_ : 0.0;
}

// Unscaled residuals and gap as a test would compute them from (x, y).
bool Ipm::converged(QpInfo& info) {
  const double c = d_->c;
  double pres = 0.0, ax_norm = 0.0, b_norm = 0.0;
  double gap_b = 0.0;
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    const double ei = 1.0 / d_->E[i];
    double viol = 0.0;
    if (t == RowType::equality) {
      viol = std::abs(ax_[i] - d_->l[i]);
      gap_b += d_->l[i] * y_[i];
      b_norm = std::max(b_norm, std::abs(d_->l[i]) * ei);
    }
    if (has_lower(t)) {
      viol = std::max(viol, d_->l[i] - ax_[i]);
      gap_b += d_->l[i] * std::min(y_[i], 0.0);
      b_norm = std::max(b_norm, std::abs(d_->l[i]) * ei);
    }
    if (has_upper(t)) {
      viol = std::max(viol, ax_[i] - d_->u[i]);
      gap_b += d_->u[i] * std::max(y_[i], 0.0);
      b_norm = std::max(b_norm, std::abs(d_->u[i]) * ei);
    }
    if (t != RowType::free) ax_norm = std::max(ax_norm, std::abs(ax_[i]) * ei);
    pres = std::max(pres, viol * ei);
  }
  double dres = 0.0, px_norm = 0.0, aty_norm = 0.0, q_norm = 0.0, xpx = 0.0, qx = 0.0;
  for (int j = 0; j < n_; ++j) {
    const double s = 1.0 / (c * d_->D[j]);
    dres = std::max(dres, std::abs(rd_[j]) * s);
    px_norm = std::max(px_norm, std::abs(px_[j]) * s);
    aty_norm = std::max(aty_norm, std::abs(aty_[j]) * s);
    q_norm = std::max(q_norm, std::abs(d_->q[j]) * s);
    xpx += x_[j] * px_[j];
    qx += d_->q[j] * x_[j];
  }
  info.primal_residual = pres;
  info.dual_residual = dres;
  info.duality_gap = std::abs(xpx + qx + gap_b) / c;
  info.objective = (0.5 * xpx + qx) / c;
  info.mu = mu_;
  const double er = set_->eps_rel, ea = set_->eps_abs;
  const bool ok_p = pres <= ea + er * std::max(ax_norm, b_norm);
  const bool ok_d = dres <= ea + er * std::max({px_norm, aty_norm, q_norm});
  const bool ok_g = info.duality_gap <= ea + er * std::max({std::abs(xpx), std::abs(qx), std::abs(gap_b)}) / c;
  return ok_p && ok_d && ok_g;
}

void Ipm::direction(bool corrector, double sigma_mu) {
  for (int j = 0; j < n_; ++j) rhs_[j] = -rd_[j];
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    double r = 0.0;
    if (t == RowType::equality) {
      r = -rpl_[i];
    } else if (t != RowType::free) {
      double g = 0.0;
      if (has_lower(t)) {
        const double rc = sl_[i] * zl_[i] + (corrector ? asl_[i] * azl_[i] - sigma_mu : 0.0);
        g += (rc + zl_[i] * rpl_[i]) / sl_[i];
      }
      if (has_upper(t)) {
        const double rc = su_[i] * zu_[i] + (corrector ? asu_[i] * azu_[i] - sigma_mu : 0.0);
        g += (-rc + zu_[i] * rpu_[i]) / su_[i];
      }
      r = -g / winv_[i];
    }
    rhs_[n_ + i] = r;
  }
  solve_refined();
  std::copy(sol_.begin(), sol_.begin() + n_, dx_.begin());
  std::copy(sol_.begin() + n_, sol_.end(), dy_.begin());
  d_->a_mul(dx_.data(), adx_.data());
  // Recover (ds, dz) row by row. The side with the larger z/s (the active
  // one, if z/s > 1) takes dz from the KKT's dy and ds from complementarity;
  // the other side(s) take ds from the linearised constraint and dz from
  // complementarity. This keeps the recovery well conditioned at both ends.
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    dsl_[i] = dsu_[i] = dzl_[i] = dzu_[i] = 0.0;
    if (t == RowType::free) {
      dy_[i] = 0.0;
      continue;
    }
    if (t == RowType::equality) continue;
    const double rcl = has_lower(t) ? sl_[i] * zl_[i] + (corrector ? asl_[i] * azl_[i] - sigma_mu : 0.0) : 0.0;
    const double rcu = has_upper(t) ? su_[i] * zu_[i] + (corrector ? asu_[i] * azu_[i] - sigma_mu : 0.0) : 0.0;
    const double ratio_l = has_lower(t) ? zl_[i] / sl_[i] : -1.0;
    const double ratio_u = has_upper(t) ? zu_[i] / su_[i] : -1.0;
    const bool active_l = ratio_l > 1.0 && ratio_l >= ratio_u;
    const bool active_u = !active_l && ratio_u > 1.0;
    if (has_lower(t) && !active_l) {
      dsl_[i] = adx_[i] + rpl_[i];
      dzl_[i] = (-rcl - zl_[i] * dsl_[i]) / sl_[i];
    }
    if (has_upper(t) && !active_u) {
      dsu_[i] = -rpu_[i] - adx_[i];
      dzu_[i] = (-rcu - zu_[i] * dsu_[i]) / su_[i];
    }
    if (active_l) {
      dzl_[i] = dzu_[i] - dy_[i];
      dsl_[i] = (-rcl - sl_[i] * dzl_[i]) / zl_[i];
    } else if (active_u) {
      dzu_[i] = dy_[i] + dzl_[i];
      dsu_[i] = (-rcu - su_[i] * dzu_[i]) / zu_[i];
    } else {
      dy_[i] = dzu_[i] - dzl_[i];
    }
  }
}

// Largest alpha in (0, 1] keeping s + alpha ds, z + alpha dz >= 0.
double Ipm::max_step() const {
  double a = 1.0;
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    if (has_lower(t)) {
      if (dsl_[i] < 0.0) a = std::min(a, -sl_[i] / dsl_[i]);
      if (dzl_[i] < 0.0) a = std::min(a, -zl_[i] / dzl_[i]);
    }
    if (has_upper(t)) {
      if (dsu_[i] < 0.0) a = std::min(a, -su_[i] / dsu_[i]);
      if (dzu_[i] < 0.0) a = std::min(a, -zu_[i] / dzu_[i]);
    }
  }
  return a;
}

// dy as a certificate: A'v = 0 and u'v+ - l'v- < 0 (unscaled, v projected
// onto the sign constraints of one-sided rows).
bool Ipm::primal_certificate() {
  double vnorm = 0.0, support = 0.0;
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    double v = dy_[i];
    if (t == RowType::free) v = 0.0;
    if (t == RowType::lower) v = std::min(v, 0.0);
    if (t == RowType::upper) v = std::max(v, 0.0);
    cert_m_[i] = v;
    vnorm = std::max(vnorm, std::abs(v * d_->E[i]));
    if (t == RowType::equality) support += d_->l[i] * v;
    if (has_upper(t)) support += d_->u[i] * std::max(v, 0.0);
    if (has_lower(t)) support += d_->l[i] * std::min(v, 0.0);
  }
  if (!(vnorm > 0.0) || !(support < -set_->eps_primal_inf * vnorm)) return false;
  d_->at_mul(cert_m_.data(), cert_n_.data());
  for (int j = 0; j < n_; ++j)
    if (std::abs(cert_n_[j] / d_->D[j]) > set_->eps_primal_inf * vnorm) return false;
  return true;
}

// dx as a certificate: Pd = 0, q'd < 0, Ad in the recession cone of [l, u].
bool Ipm::dual_certificate() {
  double dnorm = 0.0, qd = 0.0;
  for (int j = 0; j < n_; ++j) {
    dnorm = std::max(dnorm, std::abs(dx_[j] * d_->D[j]));
    qd += d_->q[j] * dx_[j];
  }
  const double eps = set_->eps_dual_inf * dnorm;
  if (!(dnorm > 0.0) || !(qd / d_->c < -eps)) return false;
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    const double a = adx_[i] / d_->E[i];
    if ((has_upper(t) || t == RowType::equality) && a > eps) return false;
    if ((has_lower(t) || t == RowType::equality) && a < -eps) return false;
  }
  d_->p_mul(dx_.data(), cert_n_.data());
  for (int j = 0; j < n_; ++j)
    if (std::abs(cert_n_[j] / (d_->c * d_->D[j])) > eps) return false;
  return true;
}

void Ipm::unscale(QpSolution& sol) const {
  for (int j = 0; j < n_; ++j) sol.x[j] = d_->D[j] * x_[j];
  for (int i = 0; i < m_; ++i) sol.y[i] = d_->E[i] * y_[i] / d_->c;
}

// Warm start from an unscaled guess (x0, y0): slacks from A x0, multipliers
// from y0, both kept at least theta inside the positive orthant.
void Ipm::warm_point(const double* x0, const double* y0, double theta) {
  fill_kkt_constant();
  rho_ = set_->reg_primal;
  delta_ = set_->reg_dual;
  for (int j = 0; j < n_; ++j) x_[j] = x0[j] / d_->D[j];
  d_->a_mul(x_.data(), ax_.data());
  for (int i = 0; i < m_; ++i) {
    const RowType t = d_->type[i];
    const double yi = y0[i] * d_->c / d_->E[i];
    sl_[i] = su_[i] = zl_[i] = zu_[i] = 0.0;
    if (has_lower(t)) {
      sl_[i] = std::max(ax_[i] - d_->l[i], theta);
      zl_[i] = std::max(-yi, theta);
    }
    if (has_upper(t)) {
      su_[i] = std::max(d_->u[i] - ax_[i], theta);
      zu_[i] = std::max(yi, theta);
    }
    y_[i] = t == RowType::free ? 0.0 : (t == RowType::equality ? yi : zu_[i] - zl_[i]);
  }
}

QpStatus Ipm::run(QpInfo& info, QpSolution& sol, const double* x0, const double* y0, double theta, int max_iter) {
  if (max_iter <= 0) max_iter = set_->max_iter;
  n_pairs_ = 0;
  for (int i = 0; i < m_; ++i) n_pairs_ += (has_lower(d_->type[i]) ? 1 : 0) + (has_upper(d_->type[i]) ? 1 : 0);
  if (x0 != nullptr && y0 != nullptr) {
    warm_point(x0, y0, theta);
  } else {
    initial_point();
  }
  info = QpInfo{};
  last_factor_ = KktFactorStatus{};
  QpStatus status = QpStatus::max_iter;
  int it = 0;
  for (;; ++it) {
    residuals();
    if (!all_finite(x_) || !all_finite(y_) || !std::isfinite(mu_)) {
      status = QpStatus::numerical_error;
      break;
    }
    const bool done = converged(info);
    if (set_->verbose)
      std::printf("qp %3d  obj % .8e  pres %.2e  dres %.2e  gap %.2e  mu %.2e  reg %.1e\n", it, info.objective,
                  info.primal_residual, info.dual_residual, info.duality_gap, mu_, rho_);
    if (done) {
      status = QpStatus::solved;
      break;
    }
    if (it >= max_iter) break;
    for (int i = 0; i < m_; ++i) {
      const RowType t = d_->type[i];
      double w = 0.0;
      if (has_lower(t)) w += zl_[i] / sl_[i];
      if (has_upper(t)) w += zu_[i] / su_[i];
      winv_[i] = w;
    }
    rho_ = set_->reg_primal;
    delta_ = set_->reg_dual;
    if (!factor(false)) {
      status = QpStatus::numerical_error;
      break;
    }
    double sigma_mu = 0.0;
    bool corr = false;
    if (n_pairs_ > 0) {
      direction(false, 0.0);
      const double a = max_step();
      double comp = 0.0;
      for (int i = 0; i < m_; ++i) {
        const RowType t = d_->type[i];
        if (has_lower(t)) comp += (sl_[i] + a * dsl_[i]) * (zl_[i] + a * dzl_[i]);
        if (has_upper(t)) comp += (su_[i] + a * dsu_[i]) * (zu_[i] + a * dzu_[i]);
      }
      const double mu_aff = comp / n_pairs_;
      const double sigma = std::clamp(std::pow(mu_aff / mu_, 3), 0.0, 1.0);
      sigma_mu = sigma * mu_;
      std::copy(dsl_.begin(), dsl_.end(), asl_.begin());
      std::copy(dsu_.begin(), dsu_.end(), asu_.begin());
      std::copy(dzl_.begin(), dzl_.end(), azl_.begin());
      std::copy(dzu_.begin(), dzu_.end(), azu_.begin());
      corr = true;
    }
    direction(corr, sigma_mu);
    if (!all_finite(dx_) || !all_finite(dy_)) {
      status = QpStatus::numerical_error;
      break;
    }
    const double pres_tol = set_->eps_abs, dres_tol = set_->eps_abs;
    if (info.primal_residual > pres_tol && primal_certificate()) {
      status = QpStatus::primal_infeasible;
      break;
    }
    if (info.dual_residual > dres_tol && dual_certificate()) {
      status = QpStatus::dual_infeasible;
      break;
    }
    const double alpha = n_pairs_ > 0 ? std::min(1.0, set_->step_fraction * max_step()) : 1.0;
    for (int j = 0; j < n_; ++j) x_[j] += alpha * dx_[j];
    for (int i = 0; i < m_; ++i) {
      const RowType t = d_->type[i];
      if (t == RowType::equality) {
        y_[i] += alpha * dy_[i];
        continue;
      }
      if (has_lower(t)) {
        sl_[i] += alpha * dsl_[i];
        zl_[i] += alpha * dzl_[i];
      }
      if (has_upper(t)) {
        su_[i] += alpha * dsu_[i];
        zu_[i] += alpha * dzu_[i];
      }
      y_[i] = zu_[i] - zl_[i];
    }
  }
  info.iterations = it;
  info.status = status;
  info.kkt_failed_pivot = last_factor_.failed_pivot;
  unscale(sol);
  if (status == QpStatus::primal_infeasible) {
    double nrm = 0.0;
    for (int i = 0; i < m_; ++i) nrm = std::max(nrm, std::abs(d_->E[i] * cert_m_[i]));
    for (int i = 0; i < m_; ++i) sol.y[i] = d_->E[i] * cert_m_[i] / nrm;
  } else if (status == QpStatus::dual_infeasible) {
    double nrm = 0.0;
    for (int j = 0; j < n_; ++j) nrm = std::max(nrm, std::abs(d_->D[j] * dx_[j]));
    for (int j = 0; j < n_; ++j) sol.x[j] = d_->D[j] * dx_[j] / nrm;
  }
  return status;
}

}  // namespace vtvl::qp
