// KktMatrix: the fixed CSC pattern of the KKT matrix and its index maps.
#include <algorithm>
#include <utility>

#include "control/qp_kkt.hpp"

namespace vtvl::qp {

namespace {
int find_entry(const KktMatrix& K, int row, int col) {
  const auto first = K.rowind.begin() + K.colptr[col];
  const auto last = K.rowind.begin() + K.colptr[col + 1];
  const auto it = std::lower_bound(first, last, row);
  return static_cast<int>(it - K.rowind.begin());
}
}  // namespace

void KktMatrix::setup(const QpData& d) {
  n = d.n;
  m = d.m;
  dim = n + m;
  std::vector<std::pair<int, int>> entries;  // (col, row)
  entries.reserve(2 * d.p_rowind.size() + 2 * d.a_rowind.size() + dim);
  for (int k = 0; k < dim; ++k) entries.emplace_back(k, k);
  for (int j = 0; j < n; ++j) {
    for (int k = d.p_colptr[j]; k < d.p_colptr[j + 1]; ++k) {
      entries.emplace_back(j, d.p_rowind[k]);
      entries.emplace_back(d.p_rowind[k], j);
    }
    for (int k = d.a_colptr[j]; k < d.a_colptr[j + 1]; ++k) {
      entries.emplace_back(j, n + d.a_rowind[k]);
      entries.emplace_back(n + d.a_rowind[k], j);
    }
  }
  std::sort(entries.begin(), entries.end());
  entries.erase(std::unique(entries.begin(), entries.end()), entries.end());
  colptr.assign(dim + 1, 0);
  rowind.resize(entries.size());
  for (size_t k = 0; k < entries.size(); ++k) {
    colptr[entries[k].first + 1]++;
    rowind[k] = entries[k].second;
  }
  for (int k = 0; k < dim; ++k) colptr[k + 1] += colptr[k];
  val.assign(rowind.size(), 0.0);

  diag.resize(dim);
  for (int k = 0; k < dim; ++k) diag[k] = find_entry(*this, k, k);
  p_upper.resize(d.p_rowind.size());
  p_lower.resize(d.p_rowind.size());
  a_lower.resize(d.a_rowind.size());
  a_upper.resize(d.a_rowind.size());
  for (int j = 0; j < n; ++j) {
    for (int k = d.p_colptr[j]; k < d.p_colptr[j + 1]; ++k) {
      p_upper[k] = find_entry(*this, d.p_rowind[k], j);
      p_lower[k] = find_entry(*this, j, d.p_rowind[k]);
    }
    for (int k = d.a_colptr[j]; k < d.a_colptr[j + 1]; ++k) {
      a_lower[k] = find_entry(*this, n + d.a_rowind[k], j);
      a_upper[k] = find_entry(*this, j, n + d.a_rowind[k]);
    }
  }
}

void KktMatrix::multiply(const double* x, double* y) const {
  std::fill(y, y + dim, 0.0);
  for (int j = 0; j < dim; ++j) {
    const double xj = x[j];
    for (int k = colptr[j]; k < colptr[j + 1]; ++k) y[rowind[k]] += val[k] * xj;
  }
}

}  // namespace vtvl::qp
