// QpData: pattern storage, value updates and Ruiz equilibration.
#include "control/qp_data.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "vtvl/errors.hpp"

namespace vtvl::qp {

namespace {
void check_csc(const CscView& M, const char* name) {
  const std::string key = std::string("qp.") + name;
  if (M.rows < 0 || M.cols < 0) throw InputError("", key, "negative dimension");
  if (!M.col_ptr) throw InputError("", key, "missing column pointers");
  if (M.col_ptr[0] != 0) throw InputError("", key, "col_ptr[0] must be 0");
  for (int j = 0; j < M.cols; ++j) {
    if (M.col_ptr[j + 1] < M.col_ptr[j]) throw InputError("", key, "column pointers must be non-decreasing");
    for (int k = M.col_ptr[j]; k < M.col_ptr[j + 1]; ++k) {
      const int r = M.row_ind[k];
      if (r < 0 || r >= M.rows) throw InputError("", key, "row index out of range");
      if (k > M.col_ptr[j] && r <= M.row_ind[k - 1])
        throw InputError("", key, "row indices must be sorted and unique within a column");
    }
  }
}
constexpr double kMinScaling = 1e-4;
constexpr double kMaxScaling = 1e4;
double limit_scaling(double norm) {
  if (norm < kMinScaling) return 1.0;
  return std::min(norm, kMaxScaling);
}
}  // namespace

void QpData::setup(const CscView& P, const CscView& A, double inf) {
  check_csc(P, "P");
  check_csc(A, "A");
  if (P.rows != P.cols) throw InputError("", "qp.P", "must be square");
  if (A.cols != P.cols) throw InputError("", "qp.A", "must have as many columns as P");
  n = P.cols;
  m = A.rows;
  infinity = inf;

  const int p_nnz_in = P.col_ptr[n];
  p_colptr.assign(n + 1, 0);
  p_src.assign(p_nnz_in, -1);
  p_rowind.clear();
  p_rowind.reserve(p_nnz_in);
  for (int j = 0; j < n; ++j) {
    for (int k = P.col_ptr[j]; k < P.col_ptr[j + 1]; ++k) {
      if (P.row_ind[k] <= j) {
        p_src[k] = static_cast<int>(p_rowind.size());
        p_rowind.push_back(P.row_ind[k]);
      }
    }
    p_colptr[j + 1] = static_cast<int>(p_rowind.size());
  }
  p_raw.assign(p_rowind.size(), 0.0);
  p_val.assign(p_rowind.size(), 0.0);

  a_colptr.assign(A.col_ptr, A.col_ptr + n + 1);
  a_rowind.assign(A.row_ind, A.row_ind + A.col_ptr[n]);
  a_raw.assign(a_rowind.size(), 0.0);
  a_val.assign(a_rowind.size(), 0.0);

  q_raw.assign(n, 0.0);
  q.assign(n, 0.0);
  l_raw.assign(m, -std::numeric_limits<double>::infinity());
  u_raw.assign(m, std::numeric_limits<double>::infinity());
  l.assign(m, 0.0);
  u.assign(m, 0.0);
  type.assign(m, RowType::free);
  D.assign(n, 1.0);
  E.assign(m, 1.0);
  c = 1.0;
  work_n.assign(n, 0.0);
  work_m.assign(m, 0.0);
}

bool QpData::set_values(const double* P_values, const double* q_in, const double* A_values, const double* l_in,
                        const double* u_in) {
  const double kInf = std::numeric_limits<double>::infinity();
  if (P_values) {
    const int nnz_in = static_cast<int>(p_src.size());
    for (int k = 0; k < nnz_in; ++k) {
      if (!std::isfinite(P_values[k])) return false;
      if (p_src[k] >= 0) p_raw[p_src[k]] = P_values[k];
    }
  }
  if (A_values) {
    for (size_t k = 0; k < a_raw.size(); ++k) {
      if (!std::isfinite(A_values[k])) return false;
      a_raw[k] = A_values[k];
    }
  }
  if (q_in) {
    for (int j = 0; j < n; ++j) {
      if (!std::isfinite(q_in[j])) return false;
      q_raw[j] = q_in[j];
    }
  }
  for (int i = 0; i < m; ++i) {
    if (l_in) {
      const double v = l_in[i];
      if (std::isnan(v)) return false;
      l_raw[i] = v <= -infinity ? -kInf : v;
    }
    if (u_in) {
      const double v = u_in[i];
      if (std::isnan(v)) return false;
      u_raw[i] = v >= infinity ? kInf : v;
    }
  }
  for (int i = 0; i < m; ++i) {
    const double lo = l_raw[i], up = u_raw[i];
    if (lo > up || lo == kInf || up == -kInf) return false;
    const bool fl = std::isfinite(lo), fu = std::isfinite(up);
    if (fl && fu && lo == up)
      type[i] = RowType::equality;
    else if (fl && fu)
      type[i] = RowType::both;
    else if (fl)
      type[i] = RowType::lower;
    else if (fu)
      type[i] = RowType::upper;
    else
      type[i] = RowType::free;
  }
  return true;
}

void QpData::scale(int iters) {
  std::copy(p_raw.begin(), p_raw.end(), p_val.begin());
  std::copy(a_raw.begin(), a_raw.end(), a_val.begin());
  std::copy(q_raw.begin(), q_raw.end(), q.begin());
  std::fill(D.begin(), D.end(), 1.0);
  std::fill(E.begin(), E.end(), 1.0);
  c = 1.0;
  std::vector<double>& dn = work_n;
  std::vector<double>& em = work_m;
  for (int it = 0; it < iters; ++it) {
    std::fill(dn.begin(), dn.end(), 0.0);
    std::fill(em.begin(), em.end(), 0.0);
    for (int j = 0; j < n; ++j) {
      for (int k = p_colptr[j]; k < p_colptr[j + 1]; ++k) {
        const double v = std::abs(p_val[k]);
        dn[j] = std::max(dn[j], v);
        dn[p_rowind[k]] = std::max(dn[p_rowind[k]], v);
      }
      for (int k = a_colptr[j]; k < a_colptr[j + 1]; ++k) {
        const double v = std::abs(a_val[k]);
        dn[j] = std::max(dn[j], v);
        em[a_rowind[k]] = std::max(em[a_rowind[k]], v);
      }
    }
    for (int j = 0; j < n; ++j) dn[j] = 1.0 / std::sqrt(limit_scaling(dn[j]));
    for (int i = 0; i < m; ++i) em[i] = 1.0 / std::sqrt(limit_scaling(em[i]));
    for (int j = 0; j < n; ++j) {
      for (int k = p_colptr[j]; k < p_colptr[j + 1]; ++k) p_val[k] *= dn[j] * dn[p_rowind[k]];
      for (int k = a_colptr[j]; k < a_colptr[j + 1]; ++k) a_val[k] *= dn[j] * em[a_rowind[k]];
      q[j] *= dn[j];
      D[j] *= dn[j];
    }
    for (int i = 0; i < m; ++i) E[i] *= em[i];

    // Cost scaling: mean column norm of P against ||q||_inf.
    std::fill(dn.begin(), dn.end(), 0.0);
    for (int j = 0; j < n; ++j)
      for (int k = p_colptr[j]; k < p_colptr[j + 1]; ++k) {
        const double v = std::abs(p_val[k]);
        dn[j] = std::max(dn[j], v);
        dn[p_rowind[k]] = std::max(dn[p_rowind[k]], v);
      }
    double mean = 0.0, qn = 0.0;
    for (int j = 0; j < n; ++j) {
      mean += dn[j];
      qn = std::max(qn, std::abs(q[j]));
    }
    mean = n > 0 ? mean / n : 0.0;
    const double ct = 1.0 / limit_scaling(std::max(mean, qn));
    for (double& v : p_val) v *= ct;
    for (double& v : q) v *= ct;
    c *= ct;
  }
  for (int i = 0; i < m; ++i) {
    l[i] = has_lower(type[i]) || type[i] == RowType::equality ? E[i] * l_raw[i] : 0.0;
    u[i] = has_upper(type[i]) || type[i] == RowType::equality ? E[i] * u_raw[i] : 0.0;
  }
}

void QpData::p_mul(const double* x, double* y) const {
  std::fill(y, y + n, 0.0);
  for (int j = 0; j < n; ++j) {
    for (int k = p_colptr[j]; k < p_colptr[j + 1]; ++k) {
      const int r = p_rowind[k];
      y[r] += p_val[k] * x[j];
      if (r != j) y[j] += p_val[k] * x[r];
    }
  }
}

void QpData::a_mul(const double* x, double* y) const {
  std::fill(y, y + m, 0.0);
  for (int j = 0; j < n; ++j)
    for (int k = a_colptr[j]; k < a_colptr[j + 1]; ++k) y[a_rowind[k]] += a_val[k] * x[j];
}

void QpData::at_mul(const double* x, double* y) const {
  for (int j = 0; j < n; ++j) {
    double s = 0.0;
    for (int k = a_colptr[j]; k < a_colptr[j + 1]; ++k) s += a_val[k] * x[a_rowind[k]];
    y[j] = s;
  }
}

}  // namespace vtvl::qp
